#include "reconstruct/skin.hpp"

#include <algorithm>
#include <random>
#include <set>
#include <string>

#include <gtest/gtest.h>

#include "reconstruct/mesh_check.hpp"
#include "reconstruct/tile_tube.hpp"
#include "tests/reconstruct/level_helpers.hpp"
#include "tests/reconstruct/shapes.hpp"

namespace lamina::reconstruct {
namespace {

using test::circle;
using test::raw_level;
using test::rectangle;

const test::Shape& shape(const std::string& name) {
  static const auto shapes = test::analytic_shapes();
  for (const auto& s : shapes)
    if (s.name == name) return s;
  throw std::runtime_error("no shape " + name);
}

std::multiset<TransitionKind> transitions(const SkinReport& report) {
  std::multiset<TransitionKind> kinds;
  for (const SlabReport& s : report.slabs)
    for (const Transition& t : s.transitions) kinds.insert(t.kind);
  return kinds;
}

// Vertices as a sorted list and triangles as sorted corner triples: equal
// meshes compare equal whatever the vertex order.
std::multiset<std::array<double, 9>> canonical(const TriangleMesh& mesh) {
  std::multiset<std::array<double, 9>> out;
  for (const auto& t : mesh.triangles) {
    // Rotate so the smallest corner comes first (keeps orientation).
    std::array<Point3, 3> c{mesh.vertices[t[0]], mesh.vertices[t[1]], mesh.vertices[t[2]]};
    auto less = [](const Point3& a, const Point3& b) { return std::tie(a.x, a.y, a.z) < std::tie(b.x, b.y, b.z); };
    while (less(c[1], c[0]) || less(c[2], c[0])) std::rotate(c.begin(), c.begin() + 1, c.end());
    out.insert({c[0].x, c[0].y, c[0].z, c[1].x, c[1].y, c[1].z, c[2].x, c[2].y, c[2].z});
  }
  return out;
}

TEST(Skin, PartialSkinIsOpenOnlyAtItsEndsAndFinishCloses) {
  const ContourSet sphere = test::slice(shape("sphere"), 2.0);
  Skin skin;
  std::size_t added = 0;
  for (const RawLevel& level : sphere.levels) {
    ASSERT_TRUE(skin.add_level(level).ok());
    ++added;
    const MeshCheck check = check_mesh(skin.mesh());
    if (added >= 2) {
      // One boundary loop per contour of the two end levels.
      // report() returns by value: keep it alive while reading from it.
      const SkinReport report = skin.report();
      EXPECT_EQ(check.boundary_loops, report.levels.front().contours + report.levels.back().contours) << "after " << added << " levels";
      EXPECT_TRUE(check.manifold);
      EXPECT_TRUE(check.oriented);
    }
  }
  ASSERT_TRUE(skin.finish().ok());
  const MeshCheck closed = check_mesh(skin.mesh());
  EXPECT_TRUE(closed.closed);
  EXPECT_TRUE(closed.outward);
  EXPECT_EQ(closed.genus, 0);
}

TEST(Skin, LevelsAddedInAnyOrderGiveTheOneShotMesh) {
  const ContourSet pants = test::slice(shape("pants"), 2.0);
  Result<Reconstruction> one_shot = reconstruct(pants);
  ASSERT_TRUE(one_shot.ok());
  std::vector<RawLevel> shuffled = pants.levels;
  std::mt19937 random(7);
  std::shuffle(shuffled.begin(), shuffled.end(), random);
  Skin skin;
  for (const RawLevel& level : shuffled) ASSERT_TRUE(skin.add_level(level).ok());
  ASSERT_TRUE(skin.finish().ok());
  EXPECT_EQ(canonical(skin.mesh()), canonical(one_shot.value().mesh));
  EXPECT_EQ(skin.report().slabs.size(), pants.levels.size() - 1);
}

TEST(Skin, InsertLevelReplacesOneSlabByTwo) {
  const test::Shape& torus = shape("torus_lying");
  const ContourSet coarse = test::slice(torus, 4.0);
  Skin skin;
  for (const RawLevel& level : coarse.levels) ASSERT_TRUE(skin.add_level(level).ok());
  ASSERT_TRUE(skin.finish().ok());
  const std::size_t slabs = skin.report().slabs.size();
  const auto z = skin.level_z();
  const double mid = 0.5 * (z[3] + z[4]);
  RawLevel refined = test::section(torus.f, mid, torus.x0, torus.y0, torus.x1, torus.y1, 0.5);
  ASSERT_TRUE(skin.insert_level(refined).ok());
  EXPECT_EQ(skin.report().slabs.size(), slabs + 1);
  ASSERT_NE(skin.slab_report(z[3]), nullptr);
  EXPECT_EQ(skin.slab_report(z[3])->upper_z, mid);
  EXPECT_EQ(skin.slab_report(mid)->upper_z, z[4]);
  const MeshCheck check = check_mesh(skin.mesh());
  EXPECT_TRUE(check.closed);
  EXPECT_EQ(check.genus, 1);
  EXPECT_EQ(check.self_intersections, 0u);
  // Outside the range it is refused.
  RawLevel outside = refined;
  outside.z = z.back() + 10;
  Status s = skin.insert_level(outside);
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.error->code, ErrorCode::kNotBetweenLevels);
}

// A snapshot is what a publisher hands to readers while the skin goes on
// growing: adding, inserting and finishing afterwards must not change it, and
// assembled it is the mesh the skin had when it was taken.
TEST(Skin, MeshSnapshotStaysAsTakenWhileTheSkinGrows) {
  const test::Shape& torus = shape("torus_lying");
  const ContourSet coarse = test::slice(torus, 4.0);
  ASSERT_GE(coarse.levels.size(), 6u);
  Skin skin;
  for (std::size_t i = 0; i + 1 < coarse.levels.size(); ++i) ASSERT_TRUE(skin.add_level(coarse.levels[i]).ok());
  const SkinMeshSnapshot snapshot = skin.mesh_snapshot();
  const TriangleMesh before = skin.mesh();
  ASSERT_FALSE(before.triangles.empty());
  EXPECT_EQ(snapshot.triangle_count(), before.triangles.size());
  EXPECT_EQ(snapshot.vertex_count(), before.vertices.size());

  const auto z = skin.level_z();
  const double mid = 0.5 * (z[2] + z[3]);
  ASSERT_TRUE(skin.insert_level(test::section(torus.f, mid, torus.x0, torus.y0, torus.x1, torus.y1, 0.5)).ok());
  ASSERT_TRUE(skin.add_level(coarse.levels.back()).ok());
  ASSERT_TRUE(skin.finish().ok());

  const TriangleMesh again = assemble_mesh(snapshot);
  EXPECT_EQ(again.triangles, before.triangles);
  ASSERT_EQ(again.vertices.size(), before.vertices.size());
  for (std::size_t i = 0; i < before.vertices.size(); ++i) {
    EXPECT_EQ(again.vertices[i].x, before.vertices[i].x);
    EXPECT_EQ(again.vertices[i].y, before.vertices[i].y);
    EXPECT_EQ(again.vertices[i].z, before.vertices[i].z);
  }
  // And a snapshot of the finished skin is its closed mesh, caps included.
  const SkinMeshSnapshot finished = skin.mesh_snapshot();
  EXPECT_EQ(finished.caps.size(), 2u);
  const MeshCheck check = check_mesh(assemble_mesh(finished));
  EXPECT_TRUE(check.closed);
  EXPECT_EQ(check.genus, 1);
  EXPECT_EQ(canonical(assemble_mesh(finished)), canonical(skin.mesh()));
}

TEST(Skin, BadInputLeavesTheSkinUnchanged) {
  Skin skin;
  ASSERT_TRUE(skin.add_level(raw_level(0, {circle(0, 0, 10, 40)})).ok());
  ASSERT_TRUE(skin.add_level(raw_level(1, {circle(0, 0, 9, 40)})).ok());
  const auto before = canonical(skin.mesh());
  const std::vector<Point2> bowtie{{0, 0}, {10, 10}, {10, 0}, {0, 10}};
  RawLevel bad = raw_level(2, {bowtie});
  bad.source_line = 42;
  Status s = skin.add_level(bad);
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.error->code, ErrorCode::kSelfIntersection);
  EXPECT_NE(s.error->message.find("line 42"), std::string::npos);
  Status duplicate = skin.add_level(raw_level(1, {circle(0, 0, 5, 20)}));
  ASSERT_FALSE(duplicate.ok());
  EXPECT_EQ(duplicate.error->code, ErrorCode::kDuplicateLevel);
  EXPECT_EQ(skin.level_count(), 2u);
  EXPECT_EQ(canonical(skin.mesh()), before);
  Skin lonely;
  ASSERT_TRUE(lonely.add_level(raw_level(0, {circle(0, 0, 10, 40)})).ok());
  EXPECT_EQ(lonely.finish().error->code, ErrorCode::kTooFewLevels);
}

// One case per shape, so that CTest spreads them over the cores.
class SkinMirror : public ::testing::TestWithParam<const char*> {};

TEST_P(SkinMirror, ReversedLevelOrderGivesTheMirrorWithTheSameTopology) {
  {
    const char* name = GetParam();
    const ContourSet up = test::slice(shape(name), 1.5);
    ContourSet down = up;
    for (RawLevel& level : down.levels) level.z = -level.z;
    std::reverse(down.levels.begin(), down.levels.end());
    Result<Reconstruction> a = reconstruct(up), b = reconstruct(down);
    ASSERT_TRUE(a.ok() && b.ok()) << name;
    const MeshCheck ca = check_mesh(a.value().mesh), cb = check_mesh(b.value().mesh);
    EXPECT_EQ(ca.genus, cb.genus) << name;
    EXPECT_EQ(ca.components, cb.components) << name;
    EXPECT_TRUE(cb.closed && cb.manifold && cb.outward) << name;
    EXPECT_EQ(cb.self_intersections, 0u) << name;
    EXPECT_NEAR(ca.volume, cb.volume, 0.01 * ca.volume) << name;
    // The mirror of each transition: births become deaths, branches merges.
    auto mirrored = transitions(b.value().report);
    auto expected = transitions(a.value().report);
    EXPECT_EQ(mirrored.count(TransitionKind::kBirth), expected.count(TransitionKind::kDeath)) << name;
    EXPECT_EQ(mirrored.count(TransitionKind::kBranch), expected.count(TransitionKind::kMerge)) << name;
    EXPECT_EQ(mirrored.count(TransitionKind::kHoleBirth), expected.count(TransitionKind::kHoleDeath)) << name;
    EXPECT_EQ(mirrored.count(TransitionKind::kCroissantDonut), expected.count(TransitionKind::kCroissantDonut)) << name;
  }
}

INSTANTIATE_TEST_SUITE_P(Shapes, SkinMirror,
                         ::testing::Values("pants", "cup", "c_into_ring", "torus_lying", "island_in_hole"),
                         [](const auto& info) { return std::string(info.param); });

TEST(Skin, ReportsTheTransitionsEachShapeImplies) {
  auto kinds = [](const char* name) {
    Result<Reconstruction> r = reconstruct(test::slice(shape(name), 1.5));
    EXPECT_TRUE(r.ok());
    return transitions(r.value().report);
  };
  const auto pants = kinds("pants");
  EXPECT_EQ(pants.count(TransitionKind::kMerge), 1u);  // two legs join going up
  const auto lying = kinds("torus_lying");
  EXPECT_EQ(lying.count(TransitionKind::kBranch), 1u);
  EXPECT_EQ(lying.count(TransitionKind::kMerge), 1u);
  const auto cup = kinds("cup");
  EXPECT_EQ(cup.count(TransitionKind::kHoleBirth), 1u);
  const auto ring = kinds("c_into_ring");
  EXPECT_EQ(ring.count(TransitionKind::kCroissantDonut), 1u);
  const auto island = kinds("island_in_hole");
  // The floor around the post is an annular flat face: the hole and the
  // island appear together (two critical points: n:m, flagged).
  EXPECT_EQ(island.count(TransitionKind::kComplex), 1u);
  EXPECT_GE(island.count(TransitionKind::kDeath), 1u);  // the post's top
  Result<Reconstruction> torus = reconstruct(test::slice(shape("torus_lying"), 1.5));
  ASSERT_TRUE(torus.ok());
  EXPECT_EQ(torus.value().report.implied_euler_characteristic, check_mesh(torus.value().mesh).euler_characteristic);
}

// A tilted blade on a spine that branches between two levels (see
// tests/reconstruct/branch_test.cpp): the blade's two sections lie side by
// side and overlap only at its tip. Either way up (a branch, a merge) the
// skin is one body without a handle, as the transitions imply.
TEST(Skin, ABladeThatTouchesItsNeighbourSectionAtItsTipAddsNoHandle) {
  const std::vector<Point2> blade{{0, 0}, {4, 0}, {4, 16}, {30, 16}, {30, 20}, {0, 20}};
  const std::vector<Point2> shifted{{-1, 10}, {3.5, 10}, {3.5, 21}, {27, 21}, {27, 18}, {31, 18}, {31, 25}, {-1, 25}};
  for (const bool branch : {true, false}) {
    ContourSet set;
    set.levels.push_back(raw_level(branch ? 0 : 3, {blade}));
    set.levels.push_back(raw_level(branch ? 3 : 0, {shifted, rectangle(-1, -1, 3, 6)}));
    Result<Reconstruction> r = reconstruct(set);
    ASSERT_TRUE(r.ok());
    const MeshCheck check = check_mesh(r.value().mesh);
    EXPECT_TRUE(check.closed && check.manifold && check.outward) << (branch ? "branch" : "merge");
    EXPECT_EQ(check.self_intersections, 0u);
    EXPECT_EQ(check.components, 1u);
    EXPECT_EQ(check.genus, 0) << (branch ? "branch" : "merge");
    EXPECT_EQ(r.value().report.implied_euler_characteristic, check.euler_characteristic);
    ASSERT_EQ(r.value().report.slabs.size(), 1u);
    const SlabReport& slab = r.value().report.slabs[0];
    ASSERT_EQ(slab.transitions.size(), 1u);
    EXPECT_EQ(slab.transitions[0].kind, branch ? TransitionKind::kBranch : TransitionKind::kMerge);
    const bool warned = std::any_of(slab.warnings.begin(), slab.warnings.end(), [](const Warning& w) {
      return w.kind == WarningKind::kNonSimpleSlab && w.message.find("more pieces than the transition allows") != std::string::npos;
    });
    EXPECT_TRUE(warned);
  }
}

// A tube whose minimum-area tiling crosses itself (femur at 120 levels, slab
// -36.25..-35.42, had 31 such pairs): the upper contour has a thin Z fold
// (a 0.1 mm sliver of material beside a 0.1 mm slit) that runs forward,
// back and forward again along an edge the lower level has smooth. The fans
// of two lower points over the fold's legs cut through each other. The
// slab is then built as a step, which cannot cross, and flagged.
std::vector<Point2> smooth_bottom() { return {{0, 0.4}, {2.5, 0.117}, {5, 0}, {7.5, 0.117}, {10, 0.4}, {10, 10}, {0, 10}}; }
std::vector<Point2> z_fold_bottom() { return {{0, 0}, {8, 0}, {4, -0.1}, {10, -0.2}, {10, 10}, {0, 10}}; }

std::size_t tiling_crossings(const std::vector<Point2>& lower, const std::vector<Point2>& upper) {
  SlabMesh slab;
  tile_tube(lower, 0, 0, upper, 1, 0, slab);
  TriangleMesh soup;
  for (const Point2& p : lower) soup.vertices.push_back({p.x, p.y, 0});
  for (const Point2& p : upper) soup.vertices.push_back({p.x, p.y, 1});
  for (const auto& t : slab.triangles) {
    std::array<std::uint32_t, 3> r{};
    for (std::size_t k = 0; k < 3; ++k)
      r[k] = index_of(t[k]) + (tag_of(t[k]) == k_upper_vertex ? static_cast<std::uint32_t>(lower.size()) : 0u);
    soup.triangles.push_back(r);
  }
  return intersecting_triangles(soup).size();
}

bool has_crossing_warning(const SlabReport& slab) {
  return std::any_of(slab.warnings.begin(), slab.warnings.end(), [&](const Warning& w) {
    return w.kind == WarningKind::kNonSimpleSlab && w.action == SuggestedAction::kInsertLevel &&
           w.suggested_z == 0.5 * (slab.lower_z + slab.upper_z) && w.message.find("crosses itself") != std::string::npos &&
           w.message.find("built as a step") != std::string::npos;
  });
}

TEST(Skin, TubeWhoseTilingCrossesItselfIsBuiltAsAStep) {
  // The mechanism: the plain tiling of the cleaned contours crosses itself.
  const Level lower = test::make_level(0, {smooth_bottom()}), upper = test::make_level(1, {z_fold_bottom()});
  ASSERT_GT(tiling_crossings(lower.contours[0].points, upper.contours[0].points), 0u);
  for (bool reversed : {false, true}) {
    ContourSet set;
    set.levels = {raw_level(reversed ? 1 : 0, {smooth_bottom()}), raw_level(reversed ? 0 : 1, {z_fold_bottom()})};
    Result<Reconstruction> r = reconstruct(set);
    ASSERT_TRUE(r.ok()) << r.error().message;
    const MeshCheck c = check_mesh(r.value().mesh);
    EXPECT_TRUE(c.closed && c.manifold && c.outward) << "reversed " << reversed;
    EXPECT_EQ(c.self_intersections, 0u) << "reversed " << reversed;
    EXPECT_EQ(c.genus, 0) << "reversed " << reversed;
    ASSERT_EQ(r.value().report.slabs.size(), 1u);
    EXPECT_TRUE(has_crossing_warning(r.value().report.slabs[0])) << "reversed " << reversed;
    EXPECT_EQ(r.value().report.implied_euler_characteristic, c.euler_characteristic);
  }
}

TEST(Skin, WallWithAHoleWhoseTilingCrossesIsSteppedWithItsHole) {
  // The same fold on a wall with a hole: the group's two tubes are stepped
  // together, and stay two annuli (a torus once capped).
  const auto hole = [](double r) {
    auto c = circle(5, 5, r, 12);
    std::reverse(c.begin(), c.end());
    return c;
  };
  ContourSet set;
  set.levels = {raw_level(0, {smooth_bottom(), hole(2)}), raw_level(1, {z_fold_bottom(), hole(2.3)})};
  Result<Reconstruction> r = reconstruct(set);
  ASSERT_TRUE(r.ok()) << r.error().message;
  const MeshCheck c = check_mesh(r.value().mesh);
  EXPECT_TRUE(c.closed && c.manifold && c.outward);
  EXPECT_EQ(c.self_intersections, 0u);
  EXPECT_EQ(c.genus, 1);
  EXPECT_EQ(c.components, 1u);
  ASSERT_EQ(r.value().report.slabs.size(), 1u);
  EXPECT_TRUE(has_crossing_warning(r.value().report.slabs[0]));
}

// A hole of one level that neither neighbour continues (femur at 60 and 120
// levels had 5 and 3): the skin would enclose a void, a closed shell of its
// own facing inwards (negative volume: not outward). A probe cannot reach a
// void, so the skin fills it, and says where to probe.
std::vector<Point2> pore() {
  auto c = circle(5, 5, 1, 12);
  std::reverse(c.begin(), c.end());
  return c;
}

bool has_cavity_warning(const SkinReport& report) {
  for (const SlabReport& slab : report.slabs)
    for (const Warning& w : slab.warnings)
      if (w.kind == WarningKind::kNonSimpleSlab && w.action == SuggestedAction::kInsertLevel &&
          w.message.find("closed above and below") != std::string::npos)
        return true;
  return false;
}

TEST(Skin, HoleClosedAboveAndBelowIsFilled) {
  const auto square = rectangle(0, 0, 10, 10);
  for (bool reversed : {false, true}) {
    ContourSet set;
    for (int k = 0; k < 5; ++k) {
      std::vector<std::vector<Point2>> contours{square};
      if (k == 2) contours.push_back(pore());
      set.levels.push_back(raw_level(reversed ? -k : k, contours));
    }
    Result<Reconstruction> r = reconstruct(set);
    ASSERT_TRUE(r.ok()) << r.error().message;
    const MeshCheck c = check_mesh(r.value().mesh);
    EXPECT_TRUE(c.closed && c.manifold && c.outward) << "reversed " << reversed;
    EXPECT_EQ(c.components, 1u) << "reversed " << reversed;
    EXPECT_EQ(c.genus, 0);
    EXPECT_EQ(c.self_intersections, 0u);
    EXPECT_NEAR(c.volume, 400, 1e-9);  // the box, without a void
    EXPECT_TRUE(has_cavity_warning(r.value().report));
    EXPECT_EQ(r.value().report.implied_euler_characteristic, c.euler_characteristic);
  }
}

TEST(Skin, FilledHoleReopensWhenALevelBetweenShowsItsWayOut) {
  // The same pore, then a level just above it where a slot joins the pore to
  // the outside: the hole is not closed above any more, the void is part of
  // the outside, and the skin is one closed surface again with the pore.
  const auto square = rectangle(0, 0, 10, 10);
  Skin skin;
  for (int k = 0; k < 5; ++k) {
    std::vector<std::vector<Point2>> contours{square};
    if (k == 2) contours.push_back(pore());
    ASSERT_TRUE(skin.add_level(raw_level(k, contours)).ok());
  }
  ASSERT_TRUE(skin.finish().ok());
  const TriangleMesh filled = skin.mesh();
  const SkinMeshSnapshot before = skin.mesh_snapshot();
  EXPECT_TRUE(has_cavity_warning(skin.report()));
  // A U around the pore's place, open to -x: material everywhere but a
  // slot from the pore to the left side.
  const std::vector<Point2> slotted{{0, 0}, {10, 0}, {10, 10}, {0, 10}, {0, 5.5}, {5.5, 5.5}, {5.5, 4.5}, {0, 4.5}};
  ASSERT_TRUE(skin.insert_level(raw_level(2.5, {slotted})).ok());
  const MeshCheck c = check_mesh(skin.mesh());
  EXPECT_TRUE(c.closed && c.manifold && c.outward);
  EXPECT_EQ(c.components, 1u);
  EXPECT_EQ(c.self_intersections, 0u);
  EXPECT_LT(c.volume, 400 - 0.5);  // the pore and the slot are void
  EXPECT_FALSE(has_cavity_warning(skin.report()));
  // The snapshot taken before is still the filled mesh.
  const TriangleMesh again = assemble_mesh(before);
  EXPECT_EQ(again.triangles, filled.triangles);
  EXPECT_EQ(before.triangle_count(), filled.triangles.size());
}

// A horn's tip beside the body on the level above, overlapping nothing on
// the level below (issue 20): joined across the slab, one part.
TEST(Skin, ATiltedFeaturesTipIsJoinedAcrossTheSlab) {
  const ContourSet contours{{raw_level(0, {circle(0, 0, 10, 60)}),
                             raw_level(1, {circle(-1, 0, 9, 60), circle(10.8, 0, 0.3, 12)}),
                             raw_level(2, {circle(-2, 0, 8, 60)})}};
  for (double reach : {1.0, 0.0}) {
    SCOPED_TRACE(reach);
    SkinOptions options;
    options.join_reach_spacings = reach;
    Result<Reconstruction> r = reconstruct(contours, options);
    ASSERT_TRUE(r.ok()) << r.error().message;
    const MeshCheck check = check_mesh(r.value().mesh);
    EXPECT_TRUE(check.closed && check.manifold && check.outward);
    EXPECT_EQ(check.self_intersections, 0u);
    EXPECT_EQ(check.genus, 0);
    EXPECT_EQ(check.components, reach > 0 ? 1u : 2u);  // unjoined, the tip is a blob of its own
    const MeshCheck fast = check_skin(r.value().mesh, r.value().report);
    EXPECT_EQ(fast.self_intersections, check.self_intersections);
    EXPECT_EQ(fast.components, check.components);
    const auto& slab = r.value().report.slabs[0];
    const bool joined = std::any_of(slab.transitions.begin(), slab.transitions.end(), [](const Transition& t) { return t.joined; });
    EXPECT_EQ(joined, reach > 0);
  }
}

// The skin's coordinates are float32 numbers, so its checks hold for a PLY
// or STL file as written; contours closer than float32 resolution keep their
// level in double, and the PLY is then written in double (issue 20).
TEST(Skin, CoordinatesAreFloat32UnlessRoundingWouldMakeContoursTouch) {
  auto on_grid = [](const TriangleMesh& mesh) {
    return std::all_of(mesh.vertices.begin(), mesh.vertices.end(),
                       [](const Point3& v) { return on_float_grid(v.x) && on_float_grid(v.y) && on_float_grid(v.z); });
  };
  // A tilted part far from the origin: crossing points, mid-slab heights.
  ContourSet apart;
  for (int k = 0; k < 4; ++k)
    apart.levels.push_back(raw_level(10.1 + 0.7 * k, {circle(150.3 + 0.4 * k, 140.7, 5 + 0.3 * k, 40, 0.1 * k)}));
  Result<Reconstruction> a = reconstruct(apart);
  ASSERT_TRUE(a.ok());
  EXPECT_TRUE(on_grid(a.value().mesh));
  // Two walls 2e-6 mm apart at x = 101 mm, where float32 steps by 7.6e-6 mm.
  ContourSet near;
  for (int k = 0; k < 3; ++k)
    near.levels.push_back(raw_level(k, {rectangle(100, 0, 101, 1), rectangle(101 + 2e-6, 0, 102, 1 + 0.1 * k)}));
  Result<Reconstruction> n = reconstruct(near);
  ASSERT_TRUE(n.ok()) << n.error().message;
  EXPECT_FALSE(on_grid(n.value().mesh));
  const auto& warnings = n.value().report.levels[0].warnings;
  EXPECT_TRUE(std::any_of(warnings.begin(), warnings.end(), [](const Warning& w) { return w.message.find("float32") != std::string::npos; }));
  const MeshCheck check = check_mesh(n.value().mesh);
  EXPECT_TRUE(check.closed && check.manifold && check.outward);
  EXPECT_EQ(check.self_intersections, 0u);
  EXPECT_EQ(check.components, 2u);
}

}  // namespace
}  // namespace lamina::reconstruct
