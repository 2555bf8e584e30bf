#include "sim/contour_trace.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "sim/part.hpp"
#include "sim/primitives.hpp"

#include <utility>
#include <vector>

namespace lamina::sim {
namespace {

double distance(Vec3 a, Vec3 b) { return std::hypot(a.x - b.x, a.y - b.y, a.z - b.z); }

std::shared_ptr<const Part> placed(const std::string& spec) {
  PartOptions o;
  o.place = Vec3{150, 150, 0};
  return Part::load(spec, o);
}

/// A closed trace round the level z = `z` of a sphere of radius 25 (centre
/// 150, 150, 25) with a 1 mm ball, starting on +x and leaving toward +y.
ContourTrace trace_sphere(double z, double step) {
  static const auto sphere = placed("sphere:25");
  const double radius = std::sqrt(26.0 * 26.0 - (z - 25) * (z - 25));
  ContourTraceRequest q;
  q.start = {150 + radius, 150, z};
  q.plane_normal = {0, 0, 1};
  q.direction_point = {150 + radius, 160, z};
  q.step_mm = step;
  q.radius_mm = 1;
  q.stop_centre = q.start;
  q.stop_diameter_mm = 2 * step;
  return trace_contour(*sphere, q);
}

TEST(ContourTrace, FollowsASphereOnceAroundOnTheBallCentreLocus) {
  for (const double z : {25.0, 40.0, 8.0}) {  // the equator, and sloped walls above and below it
    const auto t = trace_sphere(z, 0.5);
    ASSERT_TRUE(t.stopped) << t.failure;
    const double radius = std::sqrt(26.0 * 26.0 - (z - 25) * (z - 25));
    double worst = 0;
    for (const auto& p : t.points) {
      worst = std::max(worst, std::abs(distance(p.centre, {150, 150, 25}) - 26));  // on the offset sphere
      EXPECT_NEAR(p.centre.z, z, 1e-9);                                            // in the plane
      EXPECT_NEAR(std::hypot(p.normal.x, p.normal.y, p.normal.z), 1, 1e-9);
    }
    EXPECT_LT(worst, 2 * k_primitive_tolerance_mm + 1e-6) << "z " << z;
    // Once around, a step apart, toward +y first.
    EXPECT_NEAR(t.length_mm, 2 * std::numbers::pi * radius, 1.0) << "z " << z;
    EXPECT_NEAR(static_cast<double>(t.points.size()), 2 * std::numbers::pi * radius / 0.5, 3) << "z " << z;
    EXPECT_GT(t.points[1].centre.y, 150);
    EXPECT_LT(distance(t.points.back().centre, t.points.front().centre), 0.5 + 1e-6);
    // The normal points from the surface to the ball centre: radially out.
    const auto& n = t.points[t.points.size() / 3].normal;
    const auto& c = t.points[t.points.size() / 3].centre;
    EXPECT_NEAR(n.x * (c.x - 150) + n.y * (c.y - 150) + n.z * (c.z - 25), 26, 0.05);
  }
}

TEST(ContourTrace, FollowsTheInsideOfAHoleAndStopsAtTheNthEntry) {
  // A lying torus (major 30, minor 10): its hole's wall at the middle level
  // is a circle of radius 20, the ball centre's one of 19.
  const auto torus = placed("torus:30,10");
  ContourTraceRequest q;
  q.start = {150 + 19, 150, 10};
  q.plane_normal = {0, 0, 1};
  q.direction_point = {150 + 19, 140, 10};
  q.step_mm = 1;
  q.radius_mm = 1;
  q.stop_centre = q.start;
  q.stop_diameter_mm = 2;
  q.stop_entry = 2;  // twice around
  const auto t = trace_contour(*torus, q);
  ASSERT_TRUE(t.stopped) << t.failure;
  for (const auto& p : t.points) EXPECT_NEAR(std::hypot(p.centre.x - 150, p.centre.y - 150), 19, 0.01);
  EXPECT_NEAR(t.length_mm, 2 * 2 * std::numbers::pi * 19, 2.0);
  EXPECT_LT(t.points[1].centre.y, 150);  // toward the direction point
}

TEST(ContourTrace, FollowsConvexAndConcaveCornersWithoutCuttingThem) {
  // An L-shaped prism, 20 mm high: three convex corners and a concave one.
  const std::vector<std::pair<double, double>> l{{0, 0}, {40, 0}, {40, 40}, {20, 40}, {20, 20}, {0, 20}};
  TriangleMesh mesh;
  for (double z : {0.0, 20.0})
    for (const auto& [x, y] : l) mesh.vertices.push_back({x, y, z});
  const std::uint32_t n = 6;
  for (std::uint32_t i = 0; i < n; ++i) {  // the walls
    const std::uint32_t j = (i + 1) % n;
    mesh.triangles.push_back({i, j, j + n});
    mesh.triangles.push_back({i, j + n, i + n});
  }
  // The caps, fanned from the concave corner (vertex 4): bottom down, top up.
  for (std::uint32_t i : {5u, 0u, 1u, 2u}) {
    const std::uint32_t j = (i + 1) % n;
    mesh.triangles.push_back({4, j, i});
    mesh.triangles.push_back({4 + n, i + n, j + n});
  }
  PartOptions o;
  o.place = Vec3{150, 150, 0};
  const auto part = Part::from_mesh(mesh, o, "L");
  const auto box = part->bounding_box();
  ContourTraceRequest q;
  q.start = {box.min.x - 1, 0.5 * (box.min.y + box.max.y) - 5, 10};
  q.plane_normal = {0, 0, 1};
  q.direction_point = {q.start.x, q.start.y - 10, 10};
  q.step_mm = 0.5;
  q.radius_mm = 1;
  q.stop_centre = q.start;
  q.stop_diameter_mm = 1;
  const auto t = trace_contour(*part, q);
  ASSERT_TRUE(t.stopped) << t.failure;
  // Every sample touches the part and none is inside it.
  for (const auto& p : t.points) {
    EXPECT_NEAR(part->distance(p.centre), 1, 1e-4);
    EXPECT_FALSE(part->inside(p.centre));
  }
}

TEST(ContourTrace, MachineTimeSlowsInBendsAndStartsFromRest) {
  std::vector<TracedPoint> line;
  for (int i = 0; i <= 200; ++i) line.push_back({{i * 0.5, 0, 0}, {0, 1, 0}});
  // 100 mm at 10 mm/s from rest to rest at 500 mm/s^2: 10 s plus v / a.
  EXPECT_NEAR(trace_time_s(line, 10, 500), 10 + 10.0 / 500, 1e-3);
  std::vector<TracedPoint> circle;
  for (int i = 0; i <= 3600; ++i) {
    const double a = 2 * std::numbers::pi * i / 3600;
    circle.push_back({{std::cos(a), std::sin(a), 0}, {std::cos(a), std::sin(a), 0}});
  }
  // A circle of radius 1 mm: v^2 / r <= a caps the speed at sqrt(500) mm/s,
  // reached from rest and left to rest at 500 mm/s^2 (v / a more in all).
  const double capped = 2 * std::numbers::pi / std::sqrt(500.0) + std::sqrt(500.0) / 500;
  EXPECT_NEAR(trace_time_s(circle, 50, 500), capped, 0.02 * capped);
  EXPECT_EQ(trace_time_s({}, 10, 500), 0);
}

}  // namespace
}  // namespace lamina::sim
