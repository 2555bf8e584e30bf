#include "reconstruct/mesh_check.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <numbers>
#include <string>

#include <gtest/gtest.h>

#include "reconstruct/mesh_io.hpp"

namespace lamina::reconstruct {
namespace {

// Shapes of known topology, built directly as meshes (outward CCW).

void add_quad(TriangleMesh& mesh, std::uint32_t a, std::uint32_t b, std::uint32_t c, std::uint32_t d) {
  mesh.triangles.push_back({a, b, c});
  mesh.triangles.push_back({a, c, d});
}

/// Appends the box [lo, hi] (12 triangles); vertex i has coordinates from the bits of i (x, y, z).
void add_box(TriangleMesh& mesh, Point3 lo, Point3 hi) {
  const auto base = static_cast<std::uint32_t>(mesh.vertices.size());
  for (int i = 0; i < 8; ++i)
    mesh.vertices.push_back({i & 1 ? hi.x : lo.x, i & 2 ? hi.y : lo.y, i & 4 ? hi.z : lo.z});
  const auto v = [base](std::uint32_t i) { return base + i; };
  add_quad(mesh, v(0), v(2), v(3), v(1));  // z = lo
  add_quad(mesh, v(4), v(5), v(7), v(6));  // z = hi
  add_quad(mesh, v(0), v(1), v(5), v(4));  // y = lo
  add_quad(mesh, v(2), v(6), v(7), v(3));  // y = hi
  add_quad(mesh, v(0), v(4), v(6), v(2));  // x = lo
  add_quad(mesh, v(1), v(3), v(7), v(5));  // x = hi
}

TriangleMesh box(Point3 lo = {0, 0, 0}, Point3 hi = {1, 1, 1}) {
  TriangleMesh mesh;
  add_box(mesh, lo, hi);
  return mesh;
}

TriangleMesh tetrahedron(Point3 o = {0, 0, 0}) {
  TriangleMesh mesh;
  mesh.vertices = {o, {o.x + 1, o.y, o.z}, {o.x, o.y + 1, o.z}, {o.x, o.y, o.z + 1}};
  mesh.triangles = {{0, 2, 1}, {0, 1, 3}, {0, 3, 2}, {1, 2, 3}};
  return mesh;
}

TriangleMesh torus(double major, double minor, std::uint32_t around, std::uint32_t tube) {
  TriangleMesh mesh;
  for (std::uint32_t i = 0; i < around; ++i)
    for (std::uint32_t j = 0; j < tube; ++j) {
      const double u = 2 * std::numbers::pi * i / around, v = 2 * std::numbers::pi * j / tube;
      mesh.vertices.push_back({(major + minor * std::cos(v)) * std::cos(u), (major + minor * std::cos(v)) * std::sin(u),
                               minor * std::sin(v)});
    }
  const auto at = [&](std::uint32_t i, std::uint32_t j) { return (i % around) * tube + (j % tube); };
  for (std::uint32_t i = 0; i < around; ++i)
    for (std::uint32_t j = 0; j < tube; ++j) add_quad(mesh, at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1));
  return mesh;
}

TEST(MeshCheck, TetrahedronIsAClosedOutwardSphere) {
  const MeshCheck c = check_mesh(tetrahedron());
  EXPECT_EQ(c.vertices, 4u);
  EXPECT_EQ(c.edges, 6u);
  EXPECT_EQ(c.triangles, 4u);
  EXPECT_TRUE(c.closed);
  EXPECT_TRUE(c.manifold);
  EXPECT_TRUE(c.oriented);
  EXPECT_TRUE(c.outward);
  EXPECT_EQ(c.euler_characteristic, 2);
  EXPECT_EQ(c.genus, 0);
  EXPECT_EQ(c.components, 1u);
  EXPECT_EQ(c.self_intersections, 0u);
  EXPECT_NEAR(c.volume, 1.0 / 6.0, 1e-12);
  EXPECT_NEAR(c.area, 1.5 + std::sqrt(3.0) / 2.0, 1e-12);
}

TEST(MeshCheck, CubeFarFromOriginKeepsVolumeAndArea) {
  const MeshCheck c = check_mesh(box({150, 150, 10}, {152, 153, 14}));
  EXPECT_TRUE(c.closed && c.manifold && c.oriented && c.outward);
  EXPECT_EQ(c.genus, 0);
  EXPECT_EQ(c.edges, 18u);
  EXPECT_NEAR(c.volume, 24.0, 1e-9);
  EXPECT_NEAR(c.area, 2 * (6 + 8 + 12), 1e-9);
  EXPECT_EQ(c.boundary_edges, 0u);
  EXPECT_EQ(c.boundary_loops, 0u);
}

TEST(MeshCheck, AVertexNoTriangleUsesIsCountedAndLeftOutOfTheTopology) {
  TriangleMesh mesh = box();
  EXPECT_EQ(check_mesh(mesh).unreferenced_vertices, 0u);
  mesh.vertices.push_back({5, 5, 5});
  const MeshCheck check = check_mesh(mesh);
  EXPECT_EQ(check.unreferenced_vertices, 1u);
  EXPECT_EQ(check.euler_characteristic, 2);
  EXPECT_EQ(check.genus, 0);
}

TEST(MeshCheck, TorusHasGenusOne) {
  const MeshCheck c = check_mesh(torus(10, 3, 48, 24));
  EXPECT_TRUE(c.closed && c.manifold && c.oriented && c.outward);
  EXPECT_EQ(c.euler_characteristic, 0);
  EXPECT_EQ(c.genus, 1);
  EXPECT_EQ(c.components, 1u);
  EXPECT_EQ(c.self_intersections, 0u);
  const double volume = 2 * std::numbers::pi * std::numbers::pi * 10 * 9;  // polyhedron: a little less
  EXPECT_LT(c.volume, volume);
  EXPECT_GT(c.volume, 0.97 * volume);
}

TEST(MeshCheck, TwoDisjointCubesAreTwoSpheres) {
  TriangleMesh mesh = box();
  add_box(mesh, {3, 0, 0}, {4, 2, 1});
  const MeshCheck c = check_mesh(mesh);
  EXPECT_EQ(c.components, 2u);
  EXPECT_EQ(c.euler_characteristic, 4);
  EXPECT_EQ(c.genus, 0);
  EXPECT_TRUE(c.outward);
  EXPECT_NEAR(c.volume, 3.0, 1e-12);
  EXPECT_EQ(c.self_intersections, 0u);
}

TEST(MeshCheck, OpenCubeHasOneBoundaryLoopAndNoGenus) {
  TriangleMesh mesh = box();
  mesh.triangles.erase(mesh.triangles.begin() + 2, mesh.triangles.begin() + 4);  // the top face
  const MeshCheck c = check_mesh(mesh);
  EXPECT_FALSE(c.closed);
  EXPECT_FALSE(c.outward);
  EXPECT_TRUE(c.manifold);
  EXPECT_TRUE(c.oriented);
  EXPECT_EQ(c.boundary_edges, 4u);
  EXPECT_EQ(c.boundary_loops, 1u);
  EXPECT_EQ(c.euler_characteristic, 1);  // a disk
  EXPECT_EQ(c.genus, -1);
}

TEST(MeshCheck, FlippedTriangleBreaksOrientation) {
  TriangleMesh mesh = box();
  std::swap(mesh.triangles[5][1], mesh.triangles[5][2]);
  const MeshCheck c = check_mesh(mesh);
  EXPECT_TRUE(c.closed);
  EXPECT_TRUE(c.manifold);
  EXPECT_FALSE(c.oriented);
  EXPECT_FALSE(c.outward);
}

TEST(MeshCheck, InsideOutCubeIsOrientedButNotOutward) {
  TriangleMesh mesh = box();
  for (auto& t : mesh.triangles) std::swap(t[1], t[2]);
  const MeshCheck c = check_mesh(mesh);
  EXPECT_TRUE(c.oriented);
  EXPECT_FALSE(c.outward);
  EXPECT_NEAR(c.volume, -1.0, 1e-12);
}

TEST(MeshCheck, TetrahedraSharingOneVertexMakeANonManifoldVertex) {
  TriangleMesh mesh = tetrahedron();
  const TriangleMesh second = tetrahedron({1, 0, 0});
  // Reuse vertex 1 of the first for vertex 0 of the second: they touch there only.
  mesh.vertices.insert(mesh.vertices.end(), second.vertices.begin() + 1, second.vertices.end());
  const std::uint32_t map[4] = {1, 4, 5, 6};
  for (const auto& t : second.triangles) mesh.triangles.push_back({map[t[0]], map[t[1]], map[t[2]]});
  const MeshCheck c = check_mesh(mesh);
  EXPECT_TRUE(c.closed);
  EXPECT_EQ(c.non_manifold_vertices, 1u);
  EXPECT_EQ(c.non_manifold_edges, 0u);
  EXPECT_FALSE(c.manifold);
  EXPECT_EQ(c.genus, -1);
  EXPECT_EQ(c.components, 2u);
  EXPECT_EQ(c.self_intersections, 0u);
}

TEST(MeshCheck, BowtieOfTwoTrianglesIsNonManifold) {
  TriangleMesh mesh;
  mesh.vertices = {{0, 0, 0}, {1, -1, 0}, {1, 1, 0}, {-1, 1, 0}, {-1, -1, 0}};
  mesh.triangles = {{0, 1, 2}, {0, 3, 4}};
  const MeshCheck c = check_mesh(mesh);
  EXPECT_EQ(c.non_manifold_vertices, 1u);
  EXPECT_FALSE(c.manifold);
  EXPECT_EQ(c.boundary_edges, 6u);
  EXPECT_EQ(c.self_intersections, 0u);
}

TEST(MeshCheck, ThreeTrianglesOnOneEdgeMakeANonManifoldEdge) {
  TriangleMesh mesh;
  mesh.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, -1, 0.5}, {0, 0, 1}};
  mesh.triangles = {{0, 1, 2}, {1, 0, 3}, {0, 1, 4}};
  const MeshCheck c = check_mesh(mesh);
  EXPECT_EQ(c.non_manifold_edges, 1u);
  EXPECT_FALSE(c.manifold);
  EXPECT_FALSE(c.oriented);
}

TEST(MeshCheck, OverlappingCubesIntersect) {
  TriangleMesh mesh = box();
  add_box(mesh, {0.5, 0.5, 0.5}, {1.5, 1.5, 1.5});
  const MeshCheck c = check_mesh(mesh);
  EXPECT_TRUE(c.closed && c.manifold);
  EXPECT_GT(c.self_intersections, 0u);
  // The pairs themselves: as many as counted, each of one triangle of
  // either cube, in order.
  const auto pairs = intersecting_triangles(mesh);
  EXPECT_EQ(pairs.size(), c.self_intersections);
  EXPECT_TRUE(std::is_sorted(pairs.begin(), pairs.end()));
  const std::uint32_t first_cube = static_cast<std::uint32_t>(box().triangles.size());
  for (const auto& [a, b] : pairs) EXPECT_TRUE(a < first_cube && b >= first_cube) << a << " " << b;
  EXPECT_TRUE(intersecting_triangles(box()).empty());
}

TEST(MeshCheck, FoldedNeighboursIntersectAlongTheirSharedEdge) {
  // Two triangles on one edge, the second folded back onto the first.
  TriangleMesh mesh;
  mesh.vertices = {{0, 0, 0}, {1, 0, 0}, {0.5, 1, 0}, {0.5, 0.5, 0}};
  mesh.triangles = {{0, 1, 2}, {1, 0, 3}};
  EXPECT_EQ(check_mesh(mesh).self_intersections, 1u);
  mesh.vertices[3] = {0.5, -1, 0};  // unfolded: a flat quad
  EXPECT_EQ(check_mesh(mesh).self_intersections, 0u);
}

TEST(MeshCheck, TrianglesThroughASharedVertexIntersect) {
  TriangleMesh mesh;
  mesh.vertices = {{0, 0, 0}, {2, -1, 0}, {2, 1, 0}, {1, 0, -1}, {1, 0, 1}};
  mesh.triangles = {{0, 1, 2}, {0, 3, 4}};  // the second pierces the first away from vertex 0
  EXPECT_EQ(check_mesh(mesh).self_intersections, 1u);
}

TEST(MeshCheck, DegenerateTrianglesAreCountedAndSkipped) {
  TriangleMesh mesh = box();
  mesh.vertices.push_back({2, 0, 0});
  mesh.vertices.push_back({3, 0, 0});
  mesh.triangles.push_back({0, 0, 1});  // repeated index
  mesh.triangles.push_back({1, 8, 9});  // collinear
  const MeshCheck c = check_mesh(mesh);
  EXPECT_EQ(c.degenerate_triangles, 2u);
  EXPECT_EQ(c.self_intersections, 0u);
}

TEST(MeshCheck, EmptyMeshIsNotClosed) {
  const MeshCheck c = check_mesh({});
  EXPECT_FALSE(c.closed);
  EXPECT_EQ(c.components, 0u);
  EXPECT_EQ(c.genus, -1);
}

TEST(MeshCheck, BadIndexIsAnError) {
  TriangleMesh mesh = tetrahedron();
  mesh.triangles.push_back({0, 1, 7});
  EXPECT_THROW(check_mesh(mesh), std::invalid_argument);
}

TEST(Hausdorff, ShiftedCubeIsAsFarAsTheShift) {
  TriangleMesh shifted = box();
  for (auto& v : shifted.vertices) v.z += 0.25;
  EXPECT_NEAR(hausdorff_distance(box(), shifted, 1e-4), 0.25, 2e-4);
  EXPECT_NEAR(hausdorff_distance(box(), box(), 1e-4), 0.0, 1e-4);
}

TEST(Hausdorff, IsSymmetric) {
  // A small box inside a big one: from the big box's corners to the small box
  // is far; from the small box to the big one is less far.
  const TriangleMesh big = box({0, 0, 0}, {4, 4, 4});
  const TriangleMesh small = box({1, 1, 1}, {2, 2, 2});
  const double expected = std::sqrt(3.0) * 2.0;  // corner (4,4,4) to (2,2,2)
  EXPECT_NEAR(hausdorff_distance(big, small, 1e-3), expected, 2e-3);
  EXPECT_NEAR(hausdorff_distance(small, big, 1e-3), expected, 2e-3);
}

// The development meshes (DESIGN.md section 6): their topology, read from the
// data rather than taken on trust (handle is a sphere: genus 0).
struct KnownMesh {
  const char* name;
  long genus;
  std::size_t components;
};

class DevelopmentMesh : public ::testing::TestWithParam<KnownMesh> {};

TEST_P(DevelopmentMesh, HasTheExpectedTopology) {
  const KnownMesh known = GetParam();
  const TriangleMesh mesh = read_mesh_file(std::filesystem::path(LAMINA_CGAL_MESHES) / (std::string(known.name) + ".off"));
  const MeshCheck c = check_mesh(mesh);
  EXPECT_TRUE(c.closed);
  EXPECT_TRUE(c.manifold);
  EXPECT_TRUE(c.oriented);
  EXPECT_TRUE(c.outward);
  EXPECT_EQ(c.self_intersections, 0u);
  EXPECT_EQ(c.genus, known.genus);
  EXPECT_EQ(c.components, known.components);
  std::printf("%s: V %zu F %zu chi %ld genus %ld components %zu self-intersections %zu degenerate %zu outward %d\n",
              known.name, c.vertices, c.triangles, c.euler_characteristic, c.genus, c.components,
              c.self_intersections, c.degenerate_triangles, c.outward);
}

INSTANTIATE_TEST_SUITE_P(Cgal, DevelopmentMesh,
                         ::testing::Values(KnownMesh{"sphere966", 0, 1}, KnownMesh{"handle", 0, 1},
                                           KnownMesh{"rotor_small", 1, 1}, KnownMesh{"knot1", 1, 1},
                                           KnownMesh{"femur", 2, 1}, KnownMesh{"elephant", 3, 1},
                                           KnownMesh{"couplingdown", 9, 1}),
                         [](const auto& info) { return std::string(info.param.name); });

}  // namespace
}  // namespace lamina::reconstruct
