#include "reconstruct/correspondence.hpp"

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

}  // namespace
}  // namespace lamina::reconstruct
