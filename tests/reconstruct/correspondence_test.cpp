#include "reconstruct/correspondence.hpp"

#include <algorithm>

#include <gtest/gtest.h>

#include "tests/reconstruct/level_helpers.hpp"

namespace lamina::reconstruct {
namespace {

using test::circle;
using test::make_level;
using test::rectangle;

std::vector<TransitionKind> kinds(const Correspondence& c) {
  std::vector<TransitionKind> k;
  for (const Group& g : c.groups) k.push_back(g.kind);
  std::sort(k.begin(), k.end());
  return k;
}

TEST(Correspondence, NestedCirclesAreATube) {
  const Correspondence c = correspond(make_level(0, {circle(0, 0, 10, 40)}), make_level(1, {circle(1, 0, 8, 30)}));
  ASSERT_EQ(c.groups.size(), 1u);
  EXPECT_EQ(c.groups[0].kind, TransitionKind::kTube);
  EXPECT_NEAR(c.groups[0].iou, (8.0 * 8) / (10.0 * 10), 0.02);
}

TEST(Correspondence, ACAndABlobInItsMouthAreNotJoined) {
  // Boxes overlap; areas do not.
  const Correspondence c =
      correspond(make_level(0, {test::c_shape(10, 3, 3)}), make_level(1, {rectangle(0, -2, 8, 2)}));
  EXPECT_EQ(kinds(c), (std::vector<TransitionKind>{TransitionKind::kBirth, TransitionKind::kDeath}));
}

TEST(Correspondence, ABigSidewaysShiftIsPairedByShape) {
  const Correspondence c = correspond(make_level(0, {circle(0, 0, 5, 40)}), make_level(1, {circle(30, 0, 5, 40)}));
  ASSERT_EQ(c.groups.size(), 1u);
  EXPECT_EQ(c.groups[0].kind, TransitionKind::kTube);
  EXPECT_TRUE(c.groups[0].by_shape);
  // Different shapes far apart stay a death and a birth.
  const Correspondence d =
      correspond(make_level(0, {circle(0, 0, 5, 40)}), make_level(1, {rectangle(30, -1, 60, 1)}));
  EXPECT_EQ(kinds(d), (std::vector<TransitionKind>{TransitionKind::kBirth, TransitionKind::kDeath}));
}

TEST(Correspondence, BranchMergeAndNm) {
  const auto one = make_level(0, {rectangle(-10, -3, 10, 3)});
  const auto two = make_level(1, {rectangle(-9, -2, -1, 2), rectangle(1, -2, 9, 2)});
  EXPECT_EQ(kinds(correspond(one, two)), std::vector<TransitionKind>{TransitionKind::kBranch});
  EXPECT_EQ(kinds(correspond(two, one)), std::vector<TransitionKind>{TransitionKind::kMerge});
  const auto crossing = make_level(2, {rectangle(-5, -10, -3, 10), rectangle(3, -10, 5, 10)});
  const auto bars = make_level(3, {rectangle(-10, -6, 10, -4), rectangle(-10, 4, 10, 6)});
  const Correspondence c = correspond(crossing, bars);
  ASSERT_EQ(c.groups.size(), 1u);
  EXPECT_EQ(c.groups[0].kind, TransitionKind::kComplex);
}

TEST(Correspondence, CroissantDonutAndHoleBirth) {
  // A C below closes into a ring above: the hole opens through the wall.
  auto ring = make_level(1, {rectangle(-10, -10, 10, 10), rectangle(-7, -3, 7, 3)});
  auto c = make_level(0, {test::c_shape(10, 3, 3)});
  EXPECT_EQ(kinds(correspond(c, ring)), std::vector<TransitionKind>{TransitionKind::kCroissantDonut});
  EXPECT_EQ(kinds(correspond(ring, c)), std::vector<TransitionKind>{TransitionKind::kCroissantDonut});
  // A disc below an annulus: the floor of a cup.
  auto disc = make_level(0, {rectangle(-10, -10, 10, 10)});
  EXPECT_EQ(kinds(correspond(disc, ring)), std::vector<TransitionKind>{TransitionKind::kHoleBirth});
  EXPECT_EQ(kinds(correspond(ring, disc)), std::vector<TransitionKind>{TransitionKind::kHoleDeath});
  // Holes that continue make a tube with two walls to tile.
  auto ring2 = make_level(2, {rectangle(-11, -11, 11, 11), rectangle(-6, -2, 6, 2)});
  const Correspondence t = correspond(ring, ring2);
  ASSERT_EQ(t.groups.size(), 1u);
  EXPECT_EQ(t.groups[0].kind, TransitionKind::kTube);
  EXPECT_EQ(t.groups[0].tubes.size(), 2u);
}

TEST(Correspondence, AnIslandOverTheFloorIsItsOwnGroup) {
  // Cup with a post below, the same cup above without the post: the post dies alone.
  auto below = make_level(0, {rectangle(-10, -10, 10, 10), rectangle(-7, -7, 7, 7), rectangle(-2, -2, 2, 2)});
  auto above = make_level(1, {rectangle(-10, -10, 10, 10), rectangle(-7, -7, 7, 7)});
  EXPECT_EQ(kinds(correspond(below, above)), (std::vector<TransitionKind>{TransitionKind::kTube, TransitionKind::kDeath}));
}

// Joins (thin tilted features): a piece alone whose nearest piece of the
// other level is within tan 75 = 3.73 spacings, and thin (2 spacings wide).
TEST(Correspondence, ATipBesideTheNextLevelsSectionJoinsIt) {
  // A horn's tip above, 0.5 mm (half a spacing) beside the body's section.
  const auto below = make_level(0, {circle(0, 0, 10, 60)});
  const auto above = make_level(1, {circle(-1, 0, 9, 60), circle(10.8, 0, 0.3, 12)});
  const Correspondence c = correspond(below, above);
  ASSERT_EQ(c.groups.size(), 1u);
  const Group& g = c.groups[0];
  EXPECT_EQ(g.kind, TransitionKind::kBranch);
  ASSERT_EQ(g.joins.size(), 1u);
  EXPECT_FALSE(g.joins[0].lower);
  EXPECT_NEAR(g.joins[0].gap_mm, 0.5, 1e-3);
  // The tip is moved at mid-slab into the body below it: the only shift.
  ASSERT_EQ(g.upper_shift.size(), 2u);
  const Point2 shift = g.upper_shift[g.upper_contours[0] == 1 ? 0 : 1];
  EXPECT_LT(shift.x, -0.5);
  EXPECT_NEAR(shift.y, 0, 1e-9);
  EXPECT_TRUE(c.near_misses.empty());
}

TEST(Correspondence, TwoSectionsAloneAndNearAreATube) {
  // A thin rod leaning 60 degrees: its sections miss each other by 0.6 mm.
  const auto below = make_level(0, {circle(0, 0, 0.4, 16)});
  const auto above = make_level(1, {circle(1.2, 0.1, 0.2, 10)});
  const Correspondence c = correspond(below, above);
  ASSERT_EQ(c.groups.size(), 1u);
  EXPECT_EQ(c.groups[0].kind, TransitionKind::kTube);
  ASSERT_EQ(c.groups[0].joins.size(), 1u);
  EXPECT_TRUE(c.groups[0].upper_shift.empty() && c.groups[0].lower_shift.empty()) << "a tube needs no shift";
}

TEST(Correspondence, SectionsBeyondTheReachStayEndsAndAreReported) {
  const auto below = make_level(0, {circle(0, 0, 0.4, 16)});
  const auto above = make_level(1, {circle(5.6, 0, 0.2, 10)});  // 5 mm apart, spacing 1: 5 spacings
  const Correspondence c = correspond(below, above);
  EXPECT_EQ(kinds(c), (std::vector<TransitionKind>{TransitionKind::kBirth, TransitionKind::kDeath}));
  ASSERT_EQ(c.near_misses.size(), 2u);  // each is the other's nearest
  EXPECT_NEAR(c.near_misses[0].gap_mm, 5.0, 1e-3);
  EXPECT_TRUE(c.near_misses[0].thin);
  // Within the reach, joined: 3.5 spacings.
  const auto reached = make_level(1, {circle(4.1, 0, 0.2, 10)});
  EXPECT_EQ(kinds(correspond(below, reached)), std::vector<TransitionKind>{TransitionKind::kTube});
  // Far beyond (more than two reaches): an end like any other, not reported.
  const auto far = make_level(1, {circle(9, 0, 0.2, 10)});
  EXPECT_TRUE(correspond(below, far).near_misses.empty());
  // No joins at all when the reach is 0.
  CorrespondenceOptions none;
  none.join_reach_spacings = 0;
  const auto near = make_level(1, {circle(1.2, 0.1, 0.2, 10)});
  EXPECT_EQ(kinds(correspond(below, near, none)), (std::vector<TransitionKind>{TransitionKind::kBirth, TransitionKind::kDeath}));
}

TEST(Correspondence, AWideSectionBesideAnotherIsNoThinFeature) {
  // The blob in the C's mouth is 1 mm from the C but 4 mm wide at least.
  const Correspondence c =
      correspond(make_level(0, {test::c_shape(10, 3, 3)}), make_level(1, {rectangle(0, -2, 8, 2)}));
  EXPECT_TRUE(std::all_of(c.groups.begin(), c.groups.end(), [](const Group& g) { return g.joins.empty(); }));
  ASSERT_FALSE(c.near_misses.empty());
  EXPECT_FALSE(c.near_misses[0].thin);
}

TEST(Correspondence, ATipWhoseShiftWouldOverlapItsOwnLevelIsNotJoined) {
  // The body above reaches as far as the body below: moved into the one
  // below at mid-slab, the tip would overlap the one above too.
  const auto below = make_level(0, {circle(0, 0, 10, 60)});
  const auto above = make_level(1, {circle(0, 0, 10, 60, 0.01), circle(10.8, 0, 0.3, 12)});
  const Correspondence c = correspond(below, above);
  for (const Group& g : c.groups) EXPECT_TRUE(g.joins.empty());
  ASSERT_EQ(c.near_misses.size(), 1u);
  EXPECT_TRUE(c.near_misses[0].thin);
  EXPECT_NEAR(c.near_misses[0].gap_mm, 0.5, 1e-3);
}

}  // namespace
}  // namespace lamina::reconstruct
