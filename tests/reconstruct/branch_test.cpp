#include "reconstruct/branch.hpp"

#include <gtest/gtest.h>

#include "reconstruct/mesh_check.hpp"
#include "tests/reconstruct/level_helpers.hpp"

namespace lamina::reconstruct {
namespace {

using test::circle;
using test::make_level;
using test::rectangle;

struct Built {
  TriangleMesh mesh;
  BranchResult result;
};

// The slab of one group, as a mesh: lower level, upper level, own vertices.
Built build(const Level& lower, const Level& upper, const BranchOptions& options = {}) {
  std::vector<std::size_t> lc(lower.contours.size()), uc(upper.contours.size());
  std::vector<std::uint32_t> lb, ub;
  TriangleMesh mesh;
  for (std::size_t c = 0; c < lc.size(); ++c) {
    lc[c] = c;
    lb.push_back(static_cast<std::uint32_t>(mesh.vertices.size()));
    for (const Point2& p : lower.contours[c].points) mesh.vertices.push_back({p.x, p.y, lower.z});
  }
  const auto upper_offset = static_cast<std::uint32_t>(mesh.vertices.size());
  std::uint32_t count = 0;
  for (std::size_t c = 0; c < uc.size(); ++c) {
    uc[c] = c;
    ub.push_back(count);
    count += static_cast<std::uint32_t>(upper.contours[c].points.size());
    for (const Point2& p : upper.contours[c].points) mesh.vertices.push_back({p.x, p.y, upper.z});
  }
  SlabMesh slab;
  Built out;
  out.result = build_branch(lower, lc, lb, upper, uc, ub, slab, options);
  const auto own = static_cast<std::uint32_t>(mesh.vertices.size());
  mesh.vertices.insert(mesh.vertices.end(), slab.vertices.begin(), slab.vertices.end());
  for (const auto& t : slab.triangles) {
    std::array<std::uint32_t, 3> r{};
    for (std::size_t k = 0; k < 3; ++k) {
      const std::uint32_t base = tag_of(t[k]) == k_lower_vertex ? 0 : tag_of(t[k]) == k_upper_vertex ? upper_offset : own;
      r[k] = base + index_of(t[k]);
    }
    mesh.triangles.push_back(r);
  }
  out.mesh = std::move(mesh);
  return out;
}

TEST(Branch, OneToTwoIsAnOpenManifoldBoundedByTheThreeContours) {
  const Built b = build(make_level(0, {circle(0, 0, 10, 48)}), make_level(2, {circle(-5, 0, 4, 30), circle(5, 0, 4, 30)}));
  const MeshCheck check = check_mesh(b.mesh);
  EXPECT_EQ(check.boundary_loops, 3u);
  EXPECT_TRUE(check.manifold);
  EXPECT_TRUE(check.oriented);
  EXPECT_EQ(check.self_intersections, 0u);
  EXPECT_EQ(check.degenerate_triangles, 0u);
  EXPECT_EQ(b.result.added_vertices, 0u);
  // The shelf is the disc minus the two small ones (to the rounding of the
  // points to float32, as the level holds them: 1e-7 mm each).
  EXPECT_NEAR(b.result.common_area, 2 * 30 * 16 * std::sin(2 * std::numbers::pi / 30) / 2, 1e-4);
}

TEST(Branch, CrossingBoundariesShareTheirOverlayPoints) {
  // Two overlapping rectangles that cross at four points, plus a merge.
  const Built b = build(make_level(0, {rectangle(-10, -2, 10, 2)}),
                        make_level(1, {rectangle(-8, -5, -4, 5), rectangle(4, -5, 8, 5)}));
  const MeshCheck check = check_mesh(b.mesh);
  EXPECT_EQ(check.boundary_loops, 3u);
  EXPECT_TRUE(check.manifold);
  EXPECT_TRUE(check.oriented);
  EXPECT_EQ(check.self_intersections, 0u);
  EXPECT_NEAR(b.result.common_area, 2 * 4 * 4, 1e-9);
  EXPECT_NEAR(b.result.lower_only_area, 80 - 32, 1e-9);
  EXPECT_NEAR(b.result.upper_only_area, 80 - 32, 1e-9);
}

TEST(Branch, ABirthIsAFlatBottomAtMidSlab) {
  const Level empty = make_level(0, {});
  const Built b = build(empty, make_level(2, {circle(0, 0, 5, 20)}));
  const MeshCheck check = check_mesh(b.mesh);
  EXPECT_EQ(check.boundary_loops, 1u);
  EXPECT_TRUE(check.oriented);
  for (const Point3& v : b.mesh.vertices) EXPECT_TRUE(v.z == 1 || v.z == 2);
}

// A thin tilted blade on a spine (an L in section) that branches: the upper
// level's blade lies beside the lower one's, not over it, except at its tip,
// where the two sections overlap in a small square. Glued there and at the
// spine, the two blades close a loop around the slit between them: a handle
// the part does not have (rotor_small at 30 levels, slabs 7 and 21).
Level blade_lower() { return make_level(0, {{{0, 0}, {4, 0}, {4, 16}, {30, 16}, {30, 20}, {0, 20}}}); }
Level blade_upper() {
  return make_level(3, {{{-1, 10}, {3.5, 10}, {3.5, 21}, {27, 21}, {27, 18}, {31, 18}, {31, 25}, {-1, 25}},
                        rectangle(-1, -1, 3, 6)});
}

TEST(Branch, TheGlueOfAThinBladeTouchingAtItsTipIsCutThere) {
  BranchOptions options;
  options.euler = -1;  // a branch: one pair of pants
  const Built plain = build(blade_lower(), blade_upper());
  EXPECT_EQ(check_mesh(plain.mesh).euler_characteristic, -3) << "the plain step has the handle";
  EXPECT_EQ(plain.result.separated_overlaps, 0u);
  const Built b = build(blade_lower(), blade_upper(), options);
  const MeshCheck check = check_mesh(b.mesh);
  EXPECT_EQ(b.result.separated_overlaps, 1u);
  EXPECT_EQ(check.euler_characteristic, -1);
  EXPECT_EQ(check.boundary_loops, 3u);
  EXPECT_EQ(check.components, 1u);
  EXPECT_TRUE(check.manifold);
  EXPECT_TRUE(check.oriented);
  EXPECT_EQ(check.self_intersections, 0u);
  EXPECT_EQ(check.degenerate_triangles, 0u);
  // The tip's overlap (3 x 2 mm) is now a gap of a quarter spacing around
  // mid-slab: A's top below it, B's bottom above it.
  std::size_t below = 0, above = 0;
  for (const Point3& v : b.mesh.vertices) {
    below += v.z == 1.5 - 0.375;
    above += v.z == 1.5 + 0.375;
  }
  EXPECT_EQ(below, 4u);
  EXPECT_EQ(above, 4u);
}

}  // namespace
}  // namespace lamina::reconstruct
