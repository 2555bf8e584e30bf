// The skin of analytic solids of known topology, each sliced exactly at
// three spacings: closed, manifold, oriented outward, free of
// self-intersections, with the right genus and components, and every vertex
// within one level spacing of the true surface.
#include <algorithm>
#include <cstdio>
#include <ostream>
#include <string>

#include <gtest/gtest.h>

#include "reconstruct/mesh_check.hpp"
#include "reconstruct/skin.hpp"
#include "tests/reconstruct/shapes.hpp"

namespace lamina::reconstruct {
namespace {

struct Case {
  std::size_t shape;
  double spacing;
};

void PrintTo(const Case& c, std::ostream* os) { *os << "shape " << c.shape << " at spacing " << c.spacing << " mm"; }

class ShapeTest : public ::testing::TestWithParam<Case> {};

TEST_P(ShapeTest, SkinIsAClosedManifoldWithTheRightTopology) {
  const auto shapes = test::analytic_shapes();
  const test::Shape& shape = shapes[GetParam().shape];
  const double spacing = GetParam().spacing;
  const ContourSet contours = test::slice(shape, spacing);
  Result<Reconstruction> result = reconstruct(contours);
  ASSERT_TRUE(result.ok()) << result.error().message;
  const TriangleMesh& mesh = result.value().mesh;
  const MeshCheck check = check_mesh(mesh);
  EXPECT_TRUE(check.closed) << check.boundary_edges << " boundary edges";
  EXPECT_TRUE(check.manifold) << check.non_manifold_edges << " non-manifold edges, " << check.non_manifold_vertices
                              << " vertices";
  EXPECT_TRUE(check.oriented);
  EXPECT_TRUE(check.outward);
  EXPECT_EQ(check.self_intersections, 0u);
  EXPECT_EQ(check.degenerate_triangles, 0u);
  EXPECT_EQ(check.unreferenced_vertices, 0u);
  EXPECT_EQ(check.genus, shape.genus);
  EXPECT_EQ(check.components, shape.components);
  const SkinReport& report = result.value().report;
  // Smooth solids: no tube tiling folds through them (reconstruct/tube_fold.hpp).
  for (const SlabReport& slab : report.slabs)
    for (const Warning& w : slab.warnings) EXPECT_EQ(w.message.find("cannot be tiled"), std::string::npos) << w.message;
  if (report.ambiguous_slabs == 0) {
    EXPECT_EQ(report.implied_euler_characteristic, check.euler_characteristic);
  }
  double worst = 0;
  for (const Point3& v : mesh.vertices) worst = std::max(worst, test::distance_to_surface(shape.f, v, 2 * spacing));
  EXPECT_LE(worst, spacing) << "farthest vertex from the true surface";
  // Triangle centroids too: caps and shelves must not stray either.
  double worst_centroid = 0;
  Point3 worst_at;
  for (const auto& t : mesh.triangles) {
    const Point3 &a = mesh.vertices[t[0]], &b = mesh.vertices[t[1]], &c = mesh.vertices[t[2]];
    const Point3 g{(a.x + b.x + c.x) / 3, (a.y + b.y + c.y) / 3, (a.z + b.z + c.z) / 3};
    const double d = test::distance_to_surface(shape.f, g, 2 * spacing);
    if (d > worst_centroid) {
      worst_centroid = d;
      worst_at = g;
    }
  }
  EXPECT_LE(worst_centroid, spacing) << "farthest triangle centroid from the true surface, at (" << worst_at.x << ", "
                                      << worst_at.y << ", " << worst_at.z << "), f = " << shape.f(worst_at.x, worst_at.y, worst_at.z);
  std::printf("%-16s spacing %.2f: %zu levels, %zu triangles, genus %ld, %zu components, chi %ld, worst vertex %.3f, centroid %.3f mm\n",
              shape.name.c_str(), spacing, contours.levels.size(), check.triangles, check.genus, check.components,
              check.euler_characteristic, worst, worst_centroid);
}

std::vector<Case> cases() {
  std::vector<Case> out;
  const std::size_t n = test::analytic_shapes().size();
  for (std::size_t s = 0; s < n; ++s)
    for (double spacing : {3.0, 1.5, 1.0}) out.push_back({s, spacing});
  return out;
}

std::string case_name(const ::testing::TestParamInfo<Case>& info) {
  std::string spacing = std::to_string(static_cast<int>(info.param.spacing * 100));
  return test::analytic_shapes()[info.param.shape].name + "_spacing_" + spacing;
}

INSTANTIATE_TEST_SUITE_P(Analytic, ShapeTest, ::testing::ValuesIn(cases()), case_name);

}  // namespace
}  // namespace lamina::reconstruct
