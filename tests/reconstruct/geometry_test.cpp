#include "reconstruct/geometry.hpp"

#include <gtest/gtest.h>

namespace lamina::reconstruct {
namespace {

TEST(Geometry, SquareAreaIsSignedByOrientation) {
  const std::vector<Point2> ccw{{0, 0}, {10, 0}, {10, 10}, {0, 10}};
  const std::vector<Point2> cw{{0, 0}, {0, 10}, {10, 10}, {10, 0}};
  EXPECT_DOUBLE_EQ(signed_area(ccw), 100.0);
  EXPECT_DOUBLE_EQ(signed_area(cw), -100.0);
  EXPECT_DOUBLE_EQ(perimeter(ccw), 40.0);
}

TEST(Geometry, AreaFarFromOriginKeepsPrecision) {
  // A 1 um square at machine coordinates around 150 mm.
  const double o = 150.0, s = 0.001;
  const std::vector<Point2> square{{o, o}, {o + s, o}, {o + s, o + s}, {o, o + s}};
  EXPECT_NEAR(signed_area(square), s * s, 1e-15);
}

TEST(Geometry, DegeneratePolygonsHaveNoArea) {
  EXPECT_EQ(signed_area({}), 0.0);
  EXPECT_EQ(signed_area({{1, 1}}), 0.0);
  EXPECT_EQ(signed_area({{0, 0}, {1, 1}, {2, 2}}), 0.0);  // collinear
  EXPECT_EQ(perimeter({{3, 4}}), 0.0);
}

}  // namespace
}  // namespace lamina::reconstruct
