#include "reconstruct/cap.hpp"

#include <numeric>

#include <gtest/gtest.h>

namespace lamina::reconstruct {
namespace {

void add_loop(CapInput& input, const std::vector<Point2>& points, bool in_a, bool in_b) {
  CapLoop loop;
  loop.in_a = in_a, loop.in_b = in_b;
  for (const Point2& p : points) {
    loop.ids.push_back(static_cast<std::uint32_t>(input.points.size()));
    input.points.push_back(p);
  }
  input.loops.push_back(std::move(loop));
}

double area(const CapInput& input, const std::vector<std::array<std::uint32_t, 3>>& triangles, bool& all_ccw) {
  double total = 0;
  all_ccw = true;
  for (const auto& t : triangles) {
    const double a = signed_area({input.points[t[0]], input.points[t[1]], input.points[t[2]]});
    all_ccw = all_ccw && a > 0;
    total += a;
  }
  return total;
}

TEST(Cap, RespectsHolesAndIslandsToAnyDepth) {
  CapInput input;
  add_loop(input, {{0, 0}, {10, 0}, {10, 10}, {0, 10}}, true, false);
  add_loop(input, {{2, 2}, {2, 8}, {8, 8}, {8, 2}}, true, false);  // hole
  add_loop(input, {{4, 4}, {6, 4}, {6, 6}, {4, 6}}, true, false);  // island
  const CapOutput out = triangulate_regions(input);
  bool ccw = false;
  EXPECT_NEAR(area(input, out.triangles[1], ccw), 100 - 36 + 4, 1e-9);
  EXPECT_TRUE(ccw);
  EXPECT_NEAR(out.area[0], 36 - 4, 1e-9);  // the hole, inside the hull
  EXPECT_EQ(out.added_vertices, 0u);
}

TEST(Cap, ShelvesOfTwoOverlappingRegionsSharingTheirOverlay) {
  // A = [0, 10]^2 and B = [5, 15] x [0, 10], with every point of the
  // overlay in both loops where the boundaries meet (as branch.cpp does).
  CapInput input;
  input.points = {{0, 0}, {5, 0}, {10, 0}, {15, 0}, {15, 10}, {10, 10}, {5, 10}, {0, 10}};
  input.loops.push_back({{0, 1, 2, 5, 6, 7}, true, false});
  input.loops.push_back({{1, 2, 3, 4, 5, 6}, false, true});
  const CapOutput out = triangulate_regions(input);
  EXPECT_NEAR(out.area[1], 50, 1e-9);  // A only
  EXPECT_NEAR(out.area[2], 50, 1e-9);  // B only
  EXPECT_NEAR(out.area[3], 50, 1e-9);  // both: a shared edge toggles both
  bool ccw = false;
  EXPECT_NEAR(area(input, out.triangles[1], ccw), 50, 1e-9);
  EXPECT_TRUE(ccw);
}

}  // namespace
}  // namespace lamina::reconstruct
