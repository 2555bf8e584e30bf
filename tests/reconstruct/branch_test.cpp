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
Built build(const Level& lower, const Level& upper) {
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
  out.result = build_branch(lower, lc, lb, upper, uc, ub, slab);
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
  // The shelf is the disc minus the two small ones.
  EXPECT_NEAR(b.result.common_area, 2 * 30 * 16 * std::sin(2 * std::numbers::pi / 30) / 2, 1e-6);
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

}  // namespace
}  // namespace lamina::reconstruct
