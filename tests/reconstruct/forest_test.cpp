#include "reconstruct/forest.hpp"

#include <cmath>

#include <gtest/gtest.h>

namespace lamina::reconstruct {
namespace {

Contour square(double lo, double hi, bool ccw) {
  Contour c;
  c.points = {{lo, lo}, {hi, lo}, {hi, hi}, {lo, hi}};
  if (!ccw) std::reverse(c.points.begin(), c.points.end());
  return c;
}

TEST(Forest, NestingToAnyDepthWithWallKindsAndOrientation) {
  // Five nested squares given in scrambled order and orientation.
  std::vector<Contour> contours{square(4, 6, true), square(0, 10, false), square(3, 7, true), square(1, 9, true),
                                square(2, 8, false)};
  const Forest forest = build_forest(contours);
  const int expected_depth[] = {4, 0, 3, 1, 2};
  for (std::size_t i = 0; i < contours.size(); ++i) {
    const ForestNode& node = forest.nodes[i];
    EXPECT_EQ(node.depth, expected_depth[i]) << i;
    EXPECT_EQ(node.kind, node.depth % 2 == 0 ? WallKind::kOuter : WallKind::kHole);
    // Material on the left: outer walls counter-clockwise, holes clockwise.
    EXPECT_EQ(signed_area(contours[i].points) > 0, node.kind == WallKind::kOuter) << i;
  }
  EXPECT_EQ(forest.roots, std::vector<std::size_t>{1});
  EXPECT_EQ(forest.nodes[1].children, std::vector<std::size_t>{3});
  EXPECT_EQ(forest.nodes[0].parent, 2);
  // 100 - 64 + 36 - 16 + 4
  EXPECT_DOUBLE_EQ(material_area(forest), 60.0);
}

TEST(Forest, SeparateRootsAndAnIslandInAHole) {
  std::vector<Contour> contours{square(0, 10, true), square(20, 30, true), square(2, 8, true), square(4, 6, true)};
  const Forest forest = build_forest(contours);
  EXPECT_EQ(forest.roots, (std::vector<std::size_t>{0, 1}));
  EXPECT_EQ(forest.nodes[2].kind, WallKind::kHole);
  EXPECT_EQ(forest.nodes[3].kind, WallKind::kOuter);
  EXPECT_EQ(forest.nodes[3].depth, 2);
  EXPECT_EQ(forest.nodes[1].depth, 0);
  EXPECT_DOUBLE_EQ(material_area(forest), 100.0 - 36 + 4 + 100);
}

}  // namespace
}  // namespace lamina::reconstruct
