#include "reconstruct/likeness.hpp"

#include <gtest/gtest.h>

namespace lamina::reconstruct {
namespace {

Region rect(double x0, double y0, double x1, double y1) { return {{{x0, y0}, {x1, y0}, {x1, y1}, {x0, y1}}, {}}; }

// A C opening to +x: the 10 x 10 square minus the slot [3, 10] x [3, 7].
Region c_shape() { return {{{0, 0}, {10, 0}, {10, 3}, {3, 3}, {3, 7}, {10, 7}, {10, 10}, {0, 10}}, {}}; }

TEST(Likeness, MeasuresOfOverlappingSquares) {
  // The squares share two edges: the overlay moves one by 1e-12 of their
  // size to put the boundaries in general position (likeness.cpp), so the
  // figures are exact to about that.
  const Likeness l = likeness({rect(0, 0, 10, 10)}, {rect(5, 0, 15, 10)});
  EXPECT_NEAR(l.intersection_area, 50, 1e-9);
  EXPECT_NEAR(l.union_area, 150, 1e-9);
  EXPECT_NEAR(l.iou, 1.0 / 3, 1e-11);
  EXPECT_NEAR(l.first_only_area, 50, 1e-9);
  EXPECT_NEAR(l.second_only_area, 50, 1e-9);
  EXPECT_NEAR(l.centroid_distance, 5, 1e-12);
}

TEST(Likeness, ABlobInTheMouthOfACDoesNotOverlapIt) {
  const Likeness l = likeness({c_shape()}, {rect(5, 4, 9, 6)});
  EXPECT_EQ(l.intersection_area, 0);
  EXPECT_EQ(l.iou, 0);
  EXPECT_NEAR(l.second_only_area, 8, 1e-9);
}

TEST(Likeness, HolesCountAndAlignedLikenessIgnoresShift) {
  Region ring = rect(0, 0, 10, 10);
  ring.holes.push_back({{3, 3}, {3, 7}, {7, 7}, {7, 3}});  // clockwise
  EXPECT_NEAR(measure(ring).area, 84, 1e-12);
  const Likeness l = likeness({ring}, {rect(0, 0, 10, 10)});
  EXPECT_NEAR(l.intersection_area, 84, 1e-9);
  Region far = ring;
  for (Point2& p : far.outer) p.x += 500;
  for (Point2& p : far.holes[0]) p.x += 500;
  EXPECT_EQ(likeness({ring}, {far}).iou, 0);
  EXPECT_NEAR(aligned_likeness({ring}, {far}).iou, 1.0, 1e-9);
}

}  // namespace
}  // namespace lamina::reconstruct
