// The seed paper's degenerate cases and the mandatory degenerate geometry
// (DESIGN.md section 6): never a crash, a clear error or a valid skin with a
// warning that says what the daemon can do.
#include <gtest/gtest.h>

#include "reconstruct/mesh_check.hpp"
#include "reconstruct/skin.hpp"
#include "tests/reconstruct/level_helpers.hpp"

namespace lamina::reconstruct {
namespace {

using test::circle;
using test::raw_level;
using test::rectangle;

bool has_warning(const std::vector<Warning>& warnings, WarningKind kind, SuggestedAction action) {
  for (const Warning& w : warnings)
    if (w.kind == kind && w.action == action) return true;
  return false;
}

MeshCheck closed_check(const ContourSet& set) {
  Result<Reconstruction> r = reconstruct(set);
  EXPECT_TRUE(r.ok()) << (r.ok() ? "" : r.error().message);
  if (!r.ok()) return {};
  return check_mesh(r.value().mesh);
}

TEST(Degenerate, APointOrCollinearHitsAreRejectedWithTheirLevel) {
  ContourSet set;
  set.levels.push_back(raw_level(0, {circle(0, 0, 5, 20)}));
  set.levels.push_back(raw_level(1, {{{2, 2}, {2, 2}, {2, 2}}}));
  Result<Reconstruction> r = reconstruct(set);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().code, ErrorCode::kTooFewPoints);
  EXPECT_EQ(r.error().z, 1);
  set.levels[1] = raw_level(1, {{{0, 0}, {1, 0}, {2, 0}, {3, 0}}});
  EXPECT_EQ(reconstruct(set).error().code, ErrorCode::kTooFewPoints);
}

TEST(Degenerate, EqualZIsAnErrorNamingBothLines) {
  ContourSet set;
  set.levels.push_back(raw_level(3, {circle(0, 0, 5, 20)}));
  set.levels.push_back(raw_level(3, {circle(0, 0, 4, 20)}));
  set.levels[0].source_line = 2;
  set.levels[1].source_line = 30;
  Result<Reconstruction> r = reconstruct(set);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().code, ErrorCode::kDuplicateLevel);
  EXPECT_NE(r.error().message.find("line 30"), std::string::npos) << r.error().message;
  EXPECT_NE(r.error().message.find("line 2"), std::string::npos) << r.error().message;
}

TEST(Degenerate, ASliverGivesAClosedSkin) {
  ContourSet set;
  set.levels.push_back(raw_level(0, {{{0, 0}, {50, 0}, {25, 0.01}}}));
  set.levels.push_back(raw_level(1, {{{0, 0.02}, {50, 0.02}, {25, 0.04}}}));
  const MeshCheck check = closed_check(set);
  EXPECT_TRUE(check.closed && check.manifold && check.outward);
  EXPECT_EQ(check.genus, 0);
}

TEST(Degenerate, TouchingContoursAreRejected) {
  ContourSet set;
  set.levels.push_back(raw_level(0, {rectangle(0, 0, 10, 10), rectangle(10, 0, 20, 10)}));  // share an edge
  set.levels.push_back(raw_level(1, {rectangle(0, 0, 20, 10)}));
  Result<Reconstruction> r = reconstruct(set);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().code, ErrorCode::kContoursCross);
}

TEST(Degenerate, ALevelWithOnlyAHoleStillGivesAValidSkin) {
  // A ring, a level where only the inner wall was probed, a ring again: the
  // lone contour is taken as an outer wall (orientation in the file is free).
  ContourSet set;
  set.levels.push_back(raw_level(0, {circle(0, 0, 10, 40), circle(0, 0, 5, 30)}));
  set.levels.push_back(raw_level(1, {circle(0, 0, 5.5, 30)}));
  set.levels.push_back(raw_level(2, {circle(0, 0, 10, 40), circle(0, 0, 5, 30)}));
  const MeshCheck check = closed_check(set);
  EXPECT_TRUE(check.closed && check.manifold && check.oriented);
  EXPECT_EQ(check.self_intersections, 0u);
  // Re-probed exactly on the hole of the level below, the regions only
  // touch along the circle: the sampled solid is not a manifold there, and
  // the slab says so and asks for a shifted level.
  set.levels[1] = raw_level(1, {circle(0, 0, 5, 30)});
  Result<Reconstruction> touching = reconstruct(set);
  ASSERT_TRUE(touching.ok());
  EXPECT_TRUE(has_warning(touching.value().report.slabs[0].warnings, WarningKind::kNumeric, SuggestedAction::kShiftLevel));
}

TEST(Degenerate, ThinWallsAreReportedWithAShift) {
  Skin skin;
  ASSERT_TRUE(skin.add_level(raw_level(0, {rectangle(0, 0, 10, 10), rectangle(10.01, 0, 20, 10)})).ok());
  const LevelReport* report = skin.level_report(0);
  ASSERT_NE(report, nullptr);
  EXPECT_TRUE(has_warning(report->warnings, WarningKind::kThinWall, SuggestedAction::kShiftLevel));
}

TEST(Degenerate, APlateauIsReported) {
  // A wide flat step: a 60 mm plate under a 10 mm post, 1 mm apart.
  ContourSet set;
  set.levels.push_back(raw_level(0, {rectangle(0, 0, 60, 60)}));
  set.levels.push_back(raw_level(1, {rectangle(25, 25, 35, 35)}));
  set.levels.push_back(raw_level(2, {rectangle(25.1, 25.1, 35.1, 35.1)}));
  Result<Reconstruction> r = reconstruct(set);
  ASSERT_TRUE(r.ok());
  EXPECT_TRUE(has_warning(r.value().report.slabs[0].warnings, WarningKind::kPlateau, SuggestedAction::kShiftLevel));
  EXPECT_FALSE(has_warning(r.value().report.slabs[1].warnings, WarningKind::kPlateau, SuggestedAction::kShiftLevel));
  EXPECT_TRUE(check_mesh(r.value().mesh).closed);
}

TEST(Degenerate, ANonSimpleSlabIsAmbiguousAndAskedToBeRefined) {
  // Two vertical bars below, two horizontal bars above: 2:2 all crossing.
  Skin skin;
  ASSERT_TRUE(skin.add_level(raw_level(0, {rectangle(-5, -10, -3, 10), rectangle(3, -10, 5, 10)})).ok());
  ASSERT_TRUE(skin.add_level(raw_level(2, {rectangle(-10, -6, 10, -4), rectangle(-10, 4, 10, 6)})).ok());
  const SlabReport* slab = skin.slab_report(0);
  ASSERT_NE(slab, nullptr);
  EXPECT_TRUE(slab->ambiguous);
  ASSERT_TRUE(has_warning(slab->warnings, WarningKind::kNonSimpleSlab, SuggestedAction::kInsertLevel));
  for (const Warning& w : slab->warnings)
    if (w.kind == WarningKind::kNonSimpleSlab) {
      EXPECT_EQ(w.suggested_z, 1.0);
    }
  ASSERT_TRUE(skin.finish().ok());
  const MeshCheck ambiguous = check_mesh(skin.mesh());
  EXPECT_TRUE(ambiguous.closed && ambiguous.manifold && ambiguous.outward);
  EXPECT_EQ(ambiguous.self_intersections, 0u);
  // Refinement: the level in between is a grid (a #): both slabs become
  // simple merges/branches... or at least valid.
  ASSERT_TRUE(skin.insert_level(raw_level(1, {rectangle(-6, -7, 6, 7)})).ok());
  EXPECT_FALSE(skin.slab_report(0)->ambiguous);
  EXPECT_FALSE(skin.slab_report(1)->ambiguous);
  const MeshCheck refined = check_mesh(skin.mesh());
  EXPECT_TRUE(refined.closed && refined.manifold && refined.outward);
}

TEST(Degenerate, EmptyLevelsBetweenTwoBodies) {
  ContourSet set;
  set.levels.push_back(raw_level(0, {circle(0, 0, 5, 20)}));
  set.levels.push_back(raw_level(1, {circle(0, 0, 5, 20)}));
  set.levels.push_back(raw_level(2, {}));
  set.levels.push_back(raw_level(3, {circle(1, 0, 4, 20)}));
  set.levels.push_back(raw_level(4, {circle(1, 0, 4, 20)}));
  const MeshCheck check = closed_check(set);
  EXPECT_TRUE(check.closed && check.manifold && check.outward);
  EXPECT_EQ(check.components, 2u);
}

}  // namespace
}  // namespace lamina::reconstruct
