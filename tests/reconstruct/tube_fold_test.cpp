// A tube whose minimum-area tiling would cut through the part (a slot that
// the next level closes over) is found and built as a step instead.
#include "reconstruct/tube_fold.hpp"

#include <algorithm>
#include <cmath>
#include <random>
#include <string>

#include <gtest/gtest.h>

#include "reconstruct/mesh_check.hpp"
#include "reconstruct/polygon_util.hpp"
#include "reconstruct/skin.hpp"
#include "reconstruct/tile_tube.hpp"
#include "tests/reconstruct/level_helpers.hpp"

namespace lamina::reconstruct {
namespace {

using test::circle;

/// Points every `step` mm along a closed polyline.
std::vector<Point2> resample(const std::vector<Point2>& corners, double step) {
  std::vector<Point2> out;
  for (std::size_t i = 0; i < corners.size(); ++i) {
    const Point2 a = corners[i], b = corners[(i + 1) % corners.size()];
    const double length = std::hypot(b.x - a.x, b.y - a.y);
    const int pieces = std::max(1, static_cast<int>(std::round(length / step)));
    for (int k = 0; k < pieces; ++k) out.push_back({a.x + (b.x - a.x) * k / pieces, a.y + (b.y - a.y) * k / pieces});
  }
  return out;
}

// A 100 x 30 mm block, counter-clockwise, with or without a slot 5 mm wide
// and 40 mm deep cut in from its left side at mid-height: the slot adds
// 80 mm to the contour, far more than the tiling's band can slide.
std::vector<Point2> block(bool slot) {
  if (!slot) return resample({{0, 0}, {100, 0}, {100, 30}, {0, 30}}, 2);
  return resample({{0, 0}, {100, 0}, {100, 30}, {0, 30}, {0, 17.5}, {40, 17.5}, {40, 12.5}, {0, 12.5}}, 2);
}

// The block of the tests below: z in [-1, 9], the slot's channel open for z in [1, 5].
double distance_to_block(const Point3& p) {
  auto box_sd = [&](double x0, double y0, double z0, double x1, double y1, double z1) {
    const double dx = std::max(x0 - p.x, p.x - x1), dy = std::max(y0 - p.y, p.y - y1), dz = std::max(z0 - p.z, p.z - z1);
    const double ox = std::max(dx, 0.0), oy = std::max(dy, 0.0), oz = std::max(dz, 0.0);
    return std::sqrt(ox * ox + oy * oy + oz * oz) + std::min(std::max({dx, dy, dz}), 0.0);
  };
  const double body = box_sd(0, 0, -1, 100, 30, 9);
  const double channel = box_sd(-1, 12.5, 1, 40, 17.5, 5);
  return std::abs(std::max(body, -channel));
}

TEST(TubeFold, ContainmentBySweepAgreesWithTheRayTest) {
  const std::vector<Point2> shape = block(true);
  std::mt19937 random(3);
  std::uniform_real_distribution<double> x(-5, 105), y(-5, 35);
  std::vector<Point2> points;
  for (int k = 0; k < 5000; ++k) points.push_back({x(random), y(random)});
  const std::vector<bool> inside = points_in_polygon(points, shape);
  std::size_t in = 0;
  for (std::size_t k = 0; k < points.size(); ++k) {
    EXPECT_EQ(inside[k], point_in_polygon(points[k], shape)) << "at (" << points[k].x << ", " << points[k].y << ")";
    in += inside[k];
  }
  // The block minus its slot is 2,800 of the 4,400 mm^2 sampled.
  EXPECT_NEAR(static_cast<double>(in) / static_cast<double>(points.size()), 2800.0 / 4400.0, 0.03);
}

TEST(TubeFold, ATubeBetweenSimilarContoursDoesNotFold) {
  const auto lower = circle(0, 0, 20, 64);
  const auto upper = circle(4, -3, 17, 57, 0.4);  // smaller, shifted, another count and start
  SlabMesh mesh;
  tile_tube(lower, 0, 0, upper, 2, 0, mesh);
  EXPECT_EQ(find_tube_folds(lower, 0, upper, 0, mesh, 0, 2.0).rungs, 0u);
  SlabMesh down;
  tile_tube(upper, 0, 0, lower, 2, 0, down);
  EXPECT_EQ(find_tube_folds(upper, 0, lower, 0, down, 0, 2.0).rungs, 0u);
}

TEST(TubeFold, ASlotClosedByTheNextLevelFoldsTheMinimumAreaTiling) {
  const auto slotted = block(true), plain = block(false);
  SlabMesh mesh;
  tile_tube(slotted, 0, 0, plain, 2, 0, mesh);
  const TubeFold fold = find_tube_folds(slotted, 0, plain, 0, mesh, 0, 2.0);
  EXPECT_GT(fold.rungs, 0u);
  EXPECT_GT(fold.worst_mm, 4.0);
  // Its worst rung starts on a wall of the slot.
  EXPECT_TRUE(std::abs(fold.where.y - 12.5) < 1e-9 || std::abs(fold.where.y - 17.5) < 1e-9)
      << "at (" << fold.where.x << ", " << fold.where.y << ")";
}

TEST(TubeFold, TheSkinBuildsAClosingSlotAsAStepNotThroughThePart) {
  const double spacing = 2;
  ContourSet set;
  for (double z : {0.0, 2.0, 4.0, 6.0, 8.0}) set.levels.push_back(test::raw_level(z, {block(z > 1 && z < 5)}));
  Result<Reconstruction> result = reconstruct(set);
  ASSERT_TRUE(result.ok()) << result.error().message;
  const TriangleMesh& mesh = result.value().mesh;
  const MeshCheck check = check_mesh(mesh);
  EXPECT_TRUE(check.closed);
  EXPECT_TRUE(check.manifold);
  EXPECT_TRUE(check.outward);
  EXPECT_EQ(check.self_intersections, 0u);
  EXPECT_EQ(check.genus, 0);
  EXPECT_EQ(check.components, 1u);

  // The slot opens in slab 0..2 and closes in 4..6: each asks for a level.
  std::vector<double> flagged;
  for (const SlabReport& slab : result.value().report.slabs)
    for (const Warning& w : slab.warnings)
      if (w.message.find("cannot be tiled") != std::string::npos) {
        EXPECT_EQ(w.kind, WarningKind::kNonSimpleSlab);
        EXPECT_EQ(w.action, SuggestedAction::kInsertLevel);
        EXPECT_DOUBLE_EQ(w.suggested_z, 0.5 * (slab.lower_z + slab.upper_z));
        flagged.push_back(slab.lower_z);
      }
  EXPECT_EQ(flagged, (std::vector<double>{0.0, 4.0}));

  // Nothing of the skin lies deep inside the block: every triangle centroid
  // is within a spacing of its surface (a fold reached 5 mm and more).
  double worst = 0;
  for (const auto& t : mesh.triangles) {
    const Point3 &a = mesh.vertices[t[0]], &b = mesh.vertices[t[1]], &c = mesh.vertices[t[2]];
    worst = std::max(worst, distance_to_block({(a.x + b.x + c.x) / 3, (a.y + b.y + c.y) / 3, (a.z + b.z + c.z) / 3}));
  }
  EXPECT_LE(worst, spacing);
}

}  // namespace
}  // namespace lamina::reconstruct
