// Primitives: closed, outward, the right topology, and within the stated
// tolerance of the analytic shape.

#include "sim/primitives.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>
#include <set>
#include <utility>

#include "sim/part.hpp"

namespace lamina::sim {
namespace {

double signed_volume(const TriangleMesh& m) {
  double sum = 0;
  for (const auto& t : m.triangles) {
    const Vec3 a = m.vertices[t[0]], b = m.vertices[t[1]], c = m.vertices[t[2]];
    sum += a.x * (b.y * c.z - b.z * c.y) - a.y * (b.x * c.z - b.z * c.x) + a.z * (b.x * c.y - b.y * c.x);
  }
  return sum / 6;
}

/// Euler characteristic V - E + F = 2 - 2 genus for one closed component.
long euler(const TriangleMesh& m) {
  std::set<std::pair<std::uint32_t, std::uint32_t>> edges;
  for (const auto& t : m.triangles)
    for (int k = 0; k < 3; ++k) {
      const auto a = t[k], b = t[(k + 1) % 3];
      edges.insert({std::min(a, b), std::max(a, b)});
    }
  return static_cast<long>(m.vertices.size()) - static_cast<long>(edges.size()) + static_cast<long>(m.triangles.size());
}

TEST(Primitives, SphereIsClosedOutwardAndWithinTolerance) {
  const double radius = 25;
  const TriangleMesh mesh = make_sphere(radius);
  const auto part = Part::from_mesh(mesh);
  EXPECT_TRUE(part->closed());
  EXPECT_FALSE(part->report().repaired);  // generated clean: nothing to repair, nothing flipped
  EXPECT_EQ(euler(part->mesh()), 2);
  for (const Vec3& v : mesh.vertices) EXPECT_NEAR(std::hypot(v.x, v.y, v.z - radius), radius, 1e-9);
  // The flat triangles stay within the tolerance of the sphere (inside it).
  const Vec3 centre{0, 0, radius};
  EXPECT_LT(radius - part->distance(centre), k_primitive_tolerance_mm);
  EXPECT_GE(radius - part->distance(centre), 0);
  const double volume = 4.0 / 3.0 * std::numbers::pi * radius * radius * radius;
  // Inscribed: a little less volume, at most area x tolerance = 3 V tol / R.
  EXPECT_LT(signed_volume(mesh), volume);
  EXPECT_GT(signed_volume(mesh) / volume, 1 - 3 * k_primitive_tolerance_mm / radius);
}

TEST(Primitives, BoxCylinderTorusDoubleTorus) {
  const auto box = Part::from_mesh(make_box(10, 20, 30));
  EXPECT_FALSE(box->report().repaired);
  EXPECT_NEAR(signed_volume(box->mesh()), 6000, 1e-9);
  EXPECT_EQ(euler(box->mesh()), 2);

  // Cylinder and tori at 0.01 mm: the topology and volume checks do not need
  // the default tolerance (the sphere test covers it), and load 5x faster.
  const double tolerance = 0.01;
  const auto cylinder = Part::from_mesh(make_cylinder(20, 40, tolerance));
  EXPECT_FALSE(cylinder->report().repaired);
  EXPECT_EQ(euler(cylinder->mesh()), 2);
  EXPECT_NEAR(signed_volume(cylinder->mesh()) / (std::numbers::pi * 400 * 40), 1, 2 * tolerance / 20);
  EXPECT_LT(20 - cylinder->distance({0, 0, 20}), tolerance);  // the side is within tolerance

  const auto torus = Part::from_mesh(make_torus(30, 10, tolerance));
  EXPECT_FALSE(torus->report().repaired);
  EXPECT_TRUE(torus->closed());
  EXPECT_EQ(euler(torus->mesh()), 0);  // genus 1
  EXPECT_NEAR(signed_volume(torus->mesh()) / (2 * std::numbers::pi * std::numbers::pi * 30 * 100), 1,
              2 * tolerance / 10);
  // The tube's surface: the centre circle lies r from the mesh (within tolerance).
  EXPECT_NEAR(torus->distance({30, 0, 10}), 10, tolerance);
  EXPECT_FALSE(torus->inside({0, 0, 10}));  // the hole
  EXPECT_TRUE(torus->inside({0, 30, 10}));  // the tube

  const auto pretzel = Part::from_mesh(make_double_torus(20, 6, 0.02));
  EXPECT_TRUE(pretzel->closed());
  EXPECT_EQ(euler(pretzel->mesh()), -2);  // genus 2
  const Box3 b = pretzel->bounding_box();
  EXPECT_NEAR(b.min.z, 0, 1e-9);
  EXPECT_NEAR(b.max.z, 12, 1e-9);
  EXPECT_NEAR((b.min.x + b.max.x) / 2, 0, 1e-9);
  EXPECT_FALSE(pretzel->inside({-23, 0, 6}));  // the two holes
  EXPECT_FALSE(pretzel->inside({23, 0, 6}));
  EXPECT_TRUE(pretzel->inside({0, 0, 6}));     // where the tori fuse
}

TEST(Primitives, SpecsBuildAndBadParametersAreRefused) {
  EXPECT_EQ(make_primitive(parse_part_spec("box:1,2,3")).triangles.size(), 12u);
  EXPECT_THROW((void)make_primitive(parse_part_spec("torus:5,5")), PartSpecError);
  EXPECT_THROW((void)make_primitive(PartSpec{PartSpec::Kind::primitive, "cone", {1, 2}}), PartSpecError);
  EXPECT_EQ(circle_segments(25, 0.002) % 4, 0u);
  // Chord sagitta within the tolerance.
  const unsigned n = circle_segments(25, 0.002);
  EXPECT_LE(25 * (1 - std::cos(std::numbers::pi / n)), 0.002);
}

}  // namespace
}  // namespace lamina::sim
