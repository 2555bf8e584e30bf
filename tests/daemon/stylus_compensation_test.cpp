#include "daemon/stylus_compensation.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

#include <gtest/gtest.h>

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
