// Thin tilted features (issue 20): the synthetic development set of
// tests/reconstruct/tilted_shapes.hpp, each sliced at 1 mm spacing at a
// generic offset, reconstructed and checked whole with check_mesh (exact
// self-intersection test of every pair): closed, manifold, outward, free of
// self-intersections, with the solid's genus and component count. Also:
// check_skin (the slabs' own counts, no second pairwise test) agrees with
// check_mesh on every shape.
//
// Requirements not met are listed in k_open_gaps with the figure
// measured; such a case reports SKIPPED (never passed), and a listed gap
// that passes fails, so the list cannot go stale.
#include <cstdio>
#include <ostream>
#include <string>
#include <string_view>

#include <gtest/gtest.h>

#include "reconstruct/mesh_check.hpp"
#include "reconstruct/skin.hpp"
#include "tests/reconstruct/tilted_shapes.hpp"

namespace lamina::reconstruct {
namespace {

struct OpenGap {
  std::string_view shape;
  std::string_view measured;
};

// Measured on this branch (see the test output): sections farther apart
// than the join reach (tan 75 degrees = 3.73 spacings, SkinOptions), or
// too wide to count as a thin feature, stay separate ends.
// None at present: all 168 cases right (release run of 2026-12-22); with
// SkinOptions::join_reach_spacings = 0 the 36 horns fail (their tips capped
// as blobs of their own) and the rest pass, so the set does test the joins.
// The empty entry only keeps the array non-empty; open_gap() skips it.
constexpr OpenGap k_open_gaps[] = {
    {"", ""},
};

const OpenGap* open_gap(const std::string& name) {
  for (const auto& gap : k_open_gaps)
    if (!gap.shape.empty() && gap.shape == name) return &gap;
  return nullptr;
}

class TiltedShapeTest : public ::testing::TestWithParam<std::size_t> {};

TEST_P(TiltedShapeTest, JoinedIntoTheRightTopologyWithoutSelfIntersection) {
  static const auto shapes = test::tilted_shapes();
  const test::TiltedShape& t = shapes[GetParam()];
  const test::Shape& shape = t.shape;
  ContourSet contours;
  for (double z = shape.z0 + 0.37 * t.spacing; z < shape.z1; z += t.spacing)
    contours.levels.push_back(test::section(shape.f, z, shape.x0, shape.y0, shape.x1, shape.y1, t.cell));
  Result<Reconstruction> result = reconstruct(contours);
  ASSERT_TRUE(result.ok()) << result.error().message;
  const TriangleMesh& mesh = result.value().mesh;
  const MeshCheck check = check_mesh(mesh);
  const MeshCheck fast = check_skin(mesh, result.value().report);
  std::size_t joins = 0, near_misses = 0;
  for (const SlabReport& slab : result.value().report.slabs) {
    for (const Transition& tr : slab.transitions) joins += tr.joined;
    for (const Warning& w : slab.warnings) near_misses += w.message.find("not joined") != std::string::npos;
  }
  std::printf("%-28s %2zu levels: genus %ld (true %ld) components %zu (true %zu), closed %d manifold %d outward %d, "
              "self-intersections %zu (slabs counted %zu), %zu joins, %zu not joined\n",
              shape.name.c_str(), contours.levels.size(), check.genus, shape.genus, check.components, shape.components,
              check.closed, check.manifold, check.outward, check.self_intersections, fast.self_intersections, joins,
              near_misses);
  EXPECT_TRUE(check.closed && check.manifold && check.outward) << check.boundary_edges << " boundary edges, "
                                                               << check.non_manifold_edges << " non-manifold edges";
  EXPECT_EQ(check.self_intersections, 0u);
  EXPECT_EQ(fast.self_intersections, check.self_intersections) << "check_skin must count what check_mesh finds";
  EXPECT_EQ(fast.genus, check.genus);
  EXPECT_EQ(fast.components, check.components);
  const bool right = check.genus == shape.genus && check.components == shape.components;
  if (const OpenGap* gap = open_gap(shape.name)) {
    EXPECT_FALSE(right) << "open gap closed: remove " << shape.name << " from k_open_gaps";
    if (!right && !HasFailure()) GTEST_SKIP() << "known gap, not met: " << gap->measured;
    return;
  }
  EXPECT_TRUE(right) << shape.name << ": genus " << check.genus << ", " << check.components << " components";
}

INSTANTIATE_TEST_SUITE_P(Synthetic, TiltedShapeTest, ::testing::Range<std::size_t>(0, test::tilted_shapes().size()),
                         [](const auto& info) { return test::tilted_shapes()[info.param].shape.name; });

}  // namespace
}  // namespace lamina::reconstruct
