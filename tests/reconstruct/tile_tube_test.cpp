#include "reconstruct/tile_tube.hpp"

#include <map>
#include <utility>

#include <gtest/gtest.h>

#include "tests/reconstruct/level_helpers.hpp"

namespace lamina::reconstruct {
namespace {

using test::circle;

Point3 at(const SlabMesh&, VertexRef r, const std::vector<Point2>& lower, const std::vector<Point2>& upper) {
  const std::uint32_t i = index_of(r);
  if (tag_of(r) == k_lower_vertex) return {lower[i].x, lower[i].y, 0};
  return {upper[i].x, upper[i].y, 1};
}

TEST(TileTube, EveryContourEdgeOnceAndNormalsOutward) {
  const auto lower = circle(0, 0, 10, 37);
  const auto upper = circle(1, 0.5, 8, 53, 1.3);  // a different count and a rotated start
  SlabMesh mesh;
  tile_tube(lower, 0, 0, upper, 1, 0, mesh);
  EXPECT_EQ(mesh.triangles.size(), lower.size() + upper.size());
  std::map<std::pair<VertexRef, VertexRef>, int> directed;
  for (const auto& t : mesh.triangles) {
    for (int k = 0; k < 3; ++k) ++directed[{t[static_cast<std::size_t>(k)], t[static_cast<std::size_t>((k + 1) % 3)]}];
    const Point3 a = at(mesh, t[0], lower, upper), b = at(mesh, t[1], lower, upper), c = at(mesh, t[2], lower, upper);
    const double ux = b.x - a.x, uy = b.y - a.y, uz = b.z - a.z, vx = c.x - a.x, vy = c.y - a.y, vz = c.z - a.z;
    const double nx = uy * vz - uz * vy, ny = uz * vx - ux * vz;
    const double gx = (a.x + b.x + c.x) / 3, gy = (a.y + b.y + c.y) / 3;
    EXPECT_GT(nx * gx + ny * gy, 0) << "normal points inward";
  }
  // The lower contour's edges run along it (seen by the tube), the upper's against it.
  for (std::size_t i = 0; i < lower.size(); ++i)
    EXPECT_EQ((directed[{k_lower_vertex | static_cast<VertexRef>(i), k_lower_vertex | static_cast<VertexRef>((i + 1) % lower.size())}]), 1);
  for (std::size_t j = 0; j < upper.size(); ++j)
    EXPECT_EQ((directed[{k_upper_vertex | static_cast<VertexRef>((j + 1) % upper.size()), k_upper_vertex | static_cast<VertexRef>(j)}]), 1);
  // Every other edge is shared by two triangles in opposite directions.
  for (const auto& [edge, count] : directed) {
    const bool contour_edge = tag_of(edge.first) == tag_of(edge.second);
    if (!contour_edge) {
      EXPECT_EQ((directed[{edge.second, edge.first}]), 1);
    }
  }
}

TEST(TileTube, BandedTilingIsNearTheFullOptimum) {
  const auto lower = circle(0, 0, 10, 300);
  std::vector<Point2> upper;
  for (const Point2& p : circle(3, -2, 7, 410, 0.7)) upper.push_back({p.x * 1.4, p.y});  // an ellipse, shifted
  SlabMesh banded, full;
  const double a = tile_tube(lower, 0, 0, upper, 2, 0, banded);
  TubeOptions everything;
  everything.band = 1000;  // the whole grid: the exact optimum for this start
  const double b = tile_tube(lower, 0, 0, upper, 2, 0, full, everything);
  EXPECT_LE(a, b * 1.01);  // the band of 16 points costs under 1% here
  EXPECT_GE(a, b * (1 - 1e-12));
}

}  // namespace
}  // namespace lamina::reconstruct
