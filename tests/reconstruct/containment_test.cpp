#include "reconstruct/containment.hpp"

#include <random>

#include <gtest/gtest.h>

#include "reconstruct/polygon_util.hpp"
#include "tests/reconstruct/level_helpers.hpp"

namespace lamina::reconstruct {
namespace {

using test::circle;
using test::rectangle;

// The strip structure answers what point_in_polygon answers, loop by loop,
// on nested and separate loops and on points of their boundaries.
TEST(LoopContainment, AgreesWithPointInPolygonOnEveryLoop) {
  const std::vector<std::vector<Point2>> loops{circle(0, 0, 10, 50), circle(0, 0, 6, 37, 0.1), circle(1, 0, 2, 12),
                                               rectangle(20, -3, 30, 3), rectangle(22, -1, 24, 1), circle(-30, 5, 4, 9)};
  std::vector<const std::vector<Point2>*> pointers;
  for (const auto& loop : loops) pointers.push_back(&loop);
  const LoopContainment containment(pointers);
  std::mt19937 random(7);
  std::uniform_real_distribution<double> x(-40, 35), y(-12, 12);
  std::vector<Point2> points;
  for (int k = 0; k < 4000; ++k) points.push_back({x(random), y(random)});
  for (const auto& loop : loops) points.insert(points.end(), loop.begin(), loop.end());  // on the boundaries
  for (const Point2& p : points) {
    std::vector<std::uint32_t> expected;
    bool odd = false;
    for (std::uint32_t l = 0; l < loops.size(); ++l)
      if (point_in_polygon(p, loops[l])) expected.push_back(l), odd = !odd;
    EXPECT_EQ(containment.containers(p), expected) << p.x << ", " << p.y;
    EXPECT_EQ(containment.inside_odd(p), odd);
  }
}

TEST(LoopContainment, NoLoopsHoldNothing) {
  const LoopContainment none({});
  EXPECT_TRUE(none.containers({0, 0}).empty());
  EXPECT_FALSE(none.inside_odd({0, 0}));
}

}  // namespace
}  // namespace lamina::reconstruct
