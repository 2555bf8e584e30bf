// Probe physics against an independent oracle: CGAL's exact point-to-mesh
// distance (Part::distance) sampled along the path. The first contact must sit
// at distance r from the mesh, and no earlier point of the path may be closer.

#include "sim/probe_physics.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "sim/part.hpp"
#include "sim/primitives.hpp"

namespace lamina::sim {
namespace {

Vec3 lerp(Vec3 a, Vec3 b, double t) { return {a.x + t * (b.x - a.x), a.y + t * (b.y - a.y), a.z + t * (b.z - a.z)}; }
double length(Vec3 a) { return std::sqrt(a.x * a.x + a.y * a.y + a.z * a.z); }

/// Checks one sweep against the oracle; returns whether it touched.
bool check_sweep(const Part& part, Vec3 from, Vec3 to, double r) {
  const auto contact = part.probe_tree().first_contact(from, to, r);
  const double path = length({to.x - from.x, to.y - from.y, to.z - from.z});
  const int samples = 150;
  const double t_end = contact ? contact->t : 1.0;
  for (int i = 0; i <= samples; ++i) {
    const double t = t_end * i / samples;
    if (contact && (t_end - t) * path < 1e-4) break;  // close to the contact, the oracle is at r
    EXPECT_GT(part.distance(lerp(from, to, t)), r - 1e-9) << "path enters the part before the reported contact, t=" << t;
  }
  if (contact) {
    EXPECT_NEAR(part.distance(contact->centre), r, 1e-6) << "contact ball centre not at distance r";
    const Vec3 centre = lerp(from, to, contact->t);
    EXPECT_NEAR(length({centre.x - contact->centre.x, centre.y - contact->centre.y, centre.z - contact->centre.z}), 0, 1e-9);
    const Vec3 gap{contact->surface_point.x - contact->centre.x, contact->surface_point.y - contact->centre.y,
                   contact->surface_point.z - contact->centre.z};
    EXPECT_NEAR(length(gap), r, 1e-6);
  }
  return contact.has_value();
}

TEST(ProbePhysics, BoxFacesEdgesAndVerticesMatchTheExactDistance) {
  const auto part = Part::from_mesh(make_box(20, 20, 20));  // x, y in [-10, 10], z in [0, 20]
  const double r = 1.5;
  // Face: straight down onto the top.
  auto face = part->probe_tree().first_contact({1, 2, 30}, {1, 2, 10}, r);
  ASSERT_TRUE(face);
  EXPECT_NEAR(face->centre.z, 20 + r, 1e-12);
  // Edge: diagonally onto the top +x edge, in the xz plane.
  auto edge = part->probe_tree().first_contact({20, 0, 30}, {0, 0, 10}, r);
  ASSERT_TRUE(edge);
  EXPECT_NEAR(length({edge->centre.x - 10, 0, edge->centre.z - 20}), r, 1e-9);
  EXPECT_NEAR(edge->surface_point.x, 10, 1e-9);
  EXPECT_NEAR(edge->surface_point.z, 20, 1e-9);
  // Vertex: along the diagonal onto the (+x, +y, top) corner.
  auto vertex = part->probe_tree().first_contact({20, 20, 30}, {10, 10, 20}, r);
  ASSERT_TRUE(vertex);
  EXPECT_NEAR(length({vertex->centre.x - 10, vertex->centre.y - 10, vertex->centre.z - 20}), r, 1e-9);
  // Grazing past an edge at exactly r + 1 um: a miss; at r - 1 um: a touch.
  EXPECT_FALSE(part->probe_tree().first_contact({-30, 10 + r + 1e-3, 20 + 1e-3}, {30, 10 + r + 1e-3, 20 + 1e-3}, r));
  EXPECT_FALSE(part->probe_tree().first_contact({-30, 0, 20 + r + 1e-6}, {30, 0, 20 + r + 1e-6}, r));
  EXPECT_TRUE(part->probe_tree().first_contact({-30, 0, 20 + r - 1e-6}, {30, 0, 20 + r - 1e-6}, r));
}

TEST(ProbePhysics, RandomSweepsAgreeWithTheOracle) {
  // Coarse tessellations: many vertices and edges in reach of every sweep.
  const TriangleMesh meshes[] = {make_sphere(10, 0.05), make_torus(12, 4, 0.05), make_box(10, 14, 6)};
  for (const TriangleMesh& mesh : meshes) {
    SCOPED_TRACE(mesh.triangles.size());
    const auto part = Part::from_mesh(mesh);
    const auto box = part->bounding_box();
    std::mt19937_64 rng(7);
    std::uniform_real_distribution<double> unit(-1, 1);
    const Vec3 mid{(box.min.x + box.max.x) / 2, (box.min.y + box.max.y) / 2, (box.min.z + box.max.z) / 2};
    int touched = 0, tried = 0;
    while (tried < 60) {
      const Vec3 from{mid.x + 25 * unit(rng), mid.y + 25 * unit(rng), mid.z + 25 * unit(rng)};
      const Vec3 to{mid.x + 10 * unit(rng), mid.y + 10 * unit(rng), mid.z + 10 * unit(rng)};
      const double r = 0.5 + std::abs(unit(rng));
      if (part->distance(from) <= r + 0.01 || part->inside(from)) continue;
      ++tried;
      if (check_sweep(*part, from, to, r)) ++touched;
    }
    EXPECT_GT(touched, 10);   // the sample exercises touches and misses
    EXPECT_LT(touched, tried);
  }
}

TEST(ProbePhysics, ABallRestingOnTheSurfaceMayLeaveButNotGoDeeper) {
  const auto part = Part::from_mesh(make_box(20, 20, 20));
  const double r = 1;
  auto contact = part->probe_tree().first_contact({0, 0, 30}, {0, 0, 0}, r);
  ASSERT_TRUE(contact);
  EXPECT_FALSE(part->probe_tree().first_contact(contact->centre, {0, 0, 30}, r));   // back up
  EXPECT_FALSE(part->probe_tree().first_contact(contact->centre, {5, 5, 30}, r));   // away, sideways
  auto deeper = part->probe_tree().first_contact(contact->centre, {0, 0, 0}, r);
  ASSERT_TRUE(deeper);
  EXPECT_EQ(deeper->t, 0);
  EXPECT_FALSE(part->probe_tree().overlaps(contact->centre, r - 1e-6));
  EXPECT_TRUE(part->probe_tree().overlaps(contact->centre, r + 1e-6));
}

TEST(ProbePhysics, DistanceAgreesWithCgal) {
  const auto part = Part::from_mesh(make_torus(12, 4, 0.05), PartOptions{1.0, Vec3{5, 5, 5}, false, nullptr});
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> unit(-20, 20);
  for (int i = 0; i < 200; ++i) {
    const Vec3 p{5 + unit(rng), 5 + unit(rng), 9 + unit(rng)};
    EXPECT_NEAR(part->probe_tree().distance(p), part->distance(p), 1e-9);
  }
}

TEST(ProbePhysics, EmptyMeshAndZeroLengthSweepNeverTouch) {
  const ProbeTree empty{TriangleMesh{}};
  EXPECT_FALSE(empty.first_contact({0, 0, 0}, {1, 1, 1}, 1));
  EXPECT_FALSE(empty.overlaps({0, 0, 0}, 1));
  const auto part = Part::from_mesh(make_box(2, 2, 2));
  EXPECT_FALSE(part->probe_tree().first_contact({0, 0, 5}, {0, 0, 5}, 1));
}

}  // namespace
}  // namespace lamina::sim
