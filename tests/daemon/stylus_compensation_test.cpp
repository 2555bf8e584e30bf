#include "daemon/stylus_compensation.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <string>

#include <gtest/gtest.h>

#include "reconstruct/contour.hpp"
#include "reconstruct/geometry.hpp"

namespace lamina::daemon {
namespace {

using reconstruct::Point2;

AssembledContour circle(double radius, int count, double toward_sign, bool clockwise = false) {
  AssembledContour c;
  for (int i = 0; i < count; ++i) {
    const double a = (clockwise ? -1 : 1) * 2 * std::numbers::pi * i / count;
    c.points.push_back({radius * std::cos(a), radius * std::sin(a)});
    c.toward_material.push_back({toward_sign * std::cos(a), toward_sign * std::sin(a)});
  }
  return c;
}

void expect_radius(const reconstruct::RawContour& c, double radius, double tolerance) {
  for (const auto& p : c.points) EXPECT_NEAR(std::hypot(p.x, p.y), radius, tolerance);
}

TEST(StylusCompensation, OuterWallMovesInwardByTheRadius) {
  AssembledLevel level;
  level.contours.push_back(circle(31, 200, -1));  // probed toward the centre: material inside
  CompensationReport report;
  const auto raw = compensate_stylus(level, 1.0, &report);
  ASSERT_EQ(raw.contours.size(), 1u);
  expect_radius(raw.contours[0], 30, 1e-3);
  EXPECT_EQ(report.contours_from_directions, 1u);
}

TEST(StylusCompensation, HoleMovesOutwardWhateverTheOrientation) {
  for (bool clockwise : {false, true}) {
    AssembledLevel level;
    level.contours.push_back(circle(9, 100, +1, clockwise));  // probed outward: material outside
    const auto raw = compensate_stylus(level, 1.0);
    ASSERT_EQ(raw.contours.size(), 1u);
    expect_radius(raw.contours[0], 10, 1e-3);
  }
}

TEST(StylusCompensation, WithoutDirectionsTheNestingDecides) {
  AssembledLevel level;
  level.contours.push_back(circle(31, 200, 0));          // outer wall
  level.contours.push_back(circle(19, 120, 0, true));    // a hole inside it
  CompensationReport report;
  const auto raw = compensate_stylus(level, 1.0, &report);
  ASSERT_EQ(raw.contours.size(), 2u);
  expect_radius(raw.contours[0], 30, 1e-3);
  expect_radius(raw.contours[1], 20, 1e-3);
  EXPECT_EQ(report.contours_from_nesting, 2u);
}

TEST(StylusCompensation, BallCentresAroundABoxGiveTheBoxWalls) {
  // Centres around a 20 x 20 box at radius 2: straight runs plus quarter arcs.
  AssembledContour c;
  const double r = 2, h = 10;
  const Point2 corners[4] = {{h, h}, {-h, h}, {-h, -h}, {h, -h}};
  for (int k = 0; k < 4; ++k) {
    const Point2 a = corners[k];
    for (int i = 0; i <= 8; ++i) {
      const double angle = std::numbers::pi / 2 * (k + i / 8.0);
      c.points.push_back({a.x + r * std::cos(angle), a.y + r * std::sin(angle)});
    }
    const Point2 b = corners[(k + 1) % 4];
    for (int i = 1; i < 10; ++i) {
      const double t = i / 10.0;
      const double angle = std::numbers::pi / 2 * (k + 1);
      c.points.push_back({a.x + (b.x - a.x) * t + r * std::cos(angle), a.y + (b.y - a.y) * t + r * std::sin(angle)});
    }
  }
  c.toward_material.assign(c.points.size(), Point2{});
  AssembledLevel level;
  level.contours.push_back(c);
  CompensationReport report;
  const auto raw = compensate_stylus(level, r, &report);
  ASSERT_EQ(raw.contours.size(), 1u);
  for (const auto& p : raw.contours[0].points) {
    const double to_wall = std::min(std::fabs(std::fabs(p.x) - h), std::fabs(std::fabs(p.y) - h));
    // Vertex normals average the edges on either side: where an arc meets a
    // straight run the offset is off by a few um.
    EXPECT_LE(std::max(std::fabs(p.x), std::fabs(p.y)), h + 0.005);
    EXPECT_LT(to_wall, 0.005) << p.x << "," << p.y;
  }
}

// Ball centres round two lobes joined by a neck 1.5 mm across (narrower than
// the 2 mm ball), turned any way: the neck's two sides, moved a radius in,
// pass each other. The surface is the two lobes, each simple, apart.
TEST(StylusCompensation, ANeckNarrowerThanTheBallLeavesTwoSimpleLobes) {
  for (double degrees : {0.0, 37.0, 151.0}) {
    SCOPED_TRACE("turned " + std::to_string(degrees));
    const double turn = degrees * std::numbers::pi / 180;
    std::vector<Point2> path;
    // Counter-clockwise: lobe at x = -12 (radius 6), neck y = +-0.75 from
    // x = -6.05 to 6.05, lobe at x = +12.
    const double a0 = std::asin(0.75 / 6);
    for (int i = 0; i <= 40; ++i) {  // right lobe, from the neck's lower side round to its upper side
      const double a = std::numbers::pi + a0 + (2 * std::numbers::pi - 2 * a0) * i / 40;
      path.push_back({12 + 6 * std::cos(a), 6 * std::sin(a)});
    }
    for (int i = 1; i < 6; ++i) path.push_back({12 - 6 * std::cos(a0) - i * (24 - 12 * std::cos(a0)) / 6, 0.75});
    for (int i = 0; i <= 40; ++i) {  // left lobe
      const double a = a0 + (2 * std::numbers::pi - 2 * a0) * i / 40;
      path.push_back({-12 + 6 * std::cos(a), 6 * std::sin(a)});
    }
    for (int i = 1; i < 6; ++i) path.push_back({-12 + 6 * std::cos(a0) + i * (24 - 12 * std::cos(a0)) / 6, -0.75});
    AssembledContour c;
    for (std::size_t i = 0; i < path.size(); ++i) {
      const Point2& prev = path[(i + path.size() - 1) % path.size()];
      const Point2& next = path[(i + 1) % path.size()];
      const double tx = next.x - prev.x, ty = next.y - prev.y, len = std::hypot(tx, ty);
      const Point2 in{-ty / len, tx / len};  // left of travel: the material
      c.points.push_back({std::cos(turn) * path[i].x - std::sin(turn) * path[i].y + 100,
                          std::sin(turn) * path[i].x + std::cos(turn) * path[i].y + 50});
      c.toward_material.push_back({std::cos(turn) * in.x - std::sin(turn) * in.y, std::sin(turn) * in.x + std::cos(turn) * in.y});
    }
    AssembledLevel level;
    level.contours.push_back(c);
    CompensationReport report;
    const auto raw = compensate_stylus(level, 1.0, &report);
    const auto clean = reconstruct::clean_level(raw);
    EXPECT_TRUE(clean) << clean.error().message;
    ASSERT_EQ(raw.contours.size(), 2u);
    EXPECT_GE(report.folds_removed, 1u);
    for (const auto& lobe : raw.contours) {
      // A disc of radius 5 about its lobe's centre, but for the neck's stub.
      EXPECT_NEAR(std::fabs(reconstruct::signed_area(lobe.points)), std::numbers::pi * 25, 0.05 * std::numbers::pi * 25);
    }
  }
}

TEST(StylusCompensation, ZeroRadiusKeepsThePoints) {
  AssembledLevel level;
  level.z = 4;
  level.contours.push_back(circle(5, 20, -1));
  const auto raw = compensate_stylus(level, 0);
  ASSERT_EQ(raw.contours.size(), 1u);
  EXPECT_EQ(raw.contours[0].points, level.contours[0].points);
  EXPECT_EQ(raw.z, 4);
}

TEST(StylusCompensation, AContourSmallerThanTheBallCollapses) {
  AssembledLevel level;
  level.contours.push_back(circle(0.5, 12, -1));  // centres on r = 0.5 with a 1 mm ball: no room
  CompensationReport report;
  const auto raw = compensate_stylus(level, 1.0, &report);
  for (const auto& c : raw.contours) EXPECT_LT(std::fabs(reconstruct::signed_area(c.points)), 0.8);
}

}  // namespace
}  // namespace lamina::daemon
