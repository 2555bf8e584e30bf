#include "reconstruct/transition.hpp"

#include <string>

#include <gtest/gtest.h>

namespace lamina::reconstruct {
namespace {

GroupShape shape(std::size_t lower, std::size_t upper) {
  GroupShape s;
  s.lower_pieces = lower;
  s.upper_pieces = upper;
  return s;
}

TEST(Transition, ClassifiesByPieceAndHoleCounts) {
  EXPECT_EQ(classify(shape(1, 1)), TransitionKind::kTube);
  EXPECT_EQ(classify(shape(0, 1)), TransitionKind::kBirth);
  EXPECT_EQ(classify(shape(1, 0)), TransitionKind::kDeath);
  EXPECT_EQ(classify(shape(1, 2)), TransitionKind::kBranch);
  EXPECT_EQ(classify(shape(2, 1)), TransitionKind::kMerge);
  EXPECT_EQ(classify(shape(2, 2)), TransitionKind::kComplex);
  EXPECT_EQ(classify(shape(1, 3)), TransitionKind::kComplex);
  GroupShape hole = shape(1, 1);
  hole.upper_unmatched_holes = 1;
  EXPECT_EQ(classify(hole), TransitionKind::kCroissantDonut);
  hole.unmatched_hole_covered = true;
  EXPECT_EQ(classify(hole), TransitionKind::kHoleBirth);
  hole.upper_unmatched_holes = 0;
  hole.lower_unmatched_holes = 1;
  EXPECT_EQ(classify(hole), TransitionKind::kHoleDeath);
  hole.lower_unmatched_holes = 2;
  EXPECT_EQ(classify(hole), TransitionKind::kComplex);
  GroupShape split = shape(1, 1);
  split.holes_one_to_one = false;
  EXPECT_EQ(classify(split), TransitionKind::kComplex);
  GroupShape branch_and_hole = shape(1, 2);
  branch_and_hole.upper_unmatched_holes = 1;
  EXPECT_EQ(classify(branch_and_hole), TransitionKind::kComplex);
}

TEST(Transition, EulerChangesAndNames) {
  EXPECT_EQ(euler_change(TransitionKind::kTube), 0);
  EXPECT_EQ(euler_change(TransitionKind::kBirth), 1);
  EXPECT_EQ(euler_change(TransitionKind::kBranch), -1);
  EXPECT_EQ(euler_change(TransitionKind::kCroissantDonut), -1);
  EXPECT_EQ(std::string(to_string(TransitionKind::kCroissantDonut)), "croissant-donut");
  EXPECT_EQ(std::string(to_string(TransitionKind::kComplex)), "n:m");
}

}  // namespace
}  // namespace lamina::reconstruct
