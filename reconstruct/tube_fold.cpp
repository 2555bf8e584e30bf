#include "reconstruct/tube_fold.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>

namespace lamina::reconstruct {
namespace {

// How far the rung d from point i of contour c (material on its left) runs
// into the material (positive) or out of it (negative), measured square to
// the nearer wall at i: at a convex corner d enters only between both
// edges' left sides, at a reflex corner beside either. A rung along a wall
// gives 0, whatever the corner.
double into_material(const std::vector<Point2>& c, std::size_t i, double dx, double dy) {
  const std::size_t n = c.size();
  const Point2& before = c[(i + n - 1) % n];
  const Point2& at = c[i];
  const Point2& after = c[(i + 1) % n];
  double ix = at.x - before.x, iy = at.y - before.y, ox = after.x - at.x, oy = after.y - at.y;
  const double li = std::hypot(ix, iy), lo = std::hypot(ox, oy);
  if (li == 0 || lo == 0) return 0;
  ix /= li, iy /= li, ox /= lo, oy /= lo;
  const double left_of_in = ix * dy - iy * dx, left_of_out = ox * dy - oy * dx;
  const bool convex = ix * oy - iy * ox >= 0;
  return convex ? std::min(left_of_in, left_of_out) : std::max(left_of_in, left_of_out);
}

// How far the rung runs the wrong way: into its own material where the other
// level's region holds the point (it should leave), or out of it where it
// does not.
double wrong_way(double into, bool inside_other) { return inside_other ? into : -into; }

}  // namespace

std::vector<bool> points_in_polygon(const std::vector<Point2>& points, const std::vector<Point2>& polygon) {
  std::vector<bool> inside(points.size(), false);
  const std::size_t n = polygon.size();
  if (n < 3 || points.empty()) return inside;
  // Edges that cross a horizontal line y = c for c in [y_low, y_high): the
  // half-open rule of point_in_polygon, so each crossing counts once.
  std::vector<std::size_t> edges;
  edges.reserve(n);
  for (std::size_t e = 0; e < n; ++e)
    if (polygon[e].y != polygon[(e + 1) % n].y) edges.push_back(e);
  auto y_low = [&](std::size_t e) { return std::min(polygon[e].y, polygon[(e + 1) % n].y); };
  auto y_high = [&](std::size_t e) { return std::max(polygon[e].y, polygon[(e + 1) % n].y); };
  std::sort(edges.begin(), edges.end(), [&](std::size_t a, std::size_t b) { return y_low(a) < y_low(b); });
  std::vector<std::size_t> order(points.size());
  std::iota(order.begin(), order.end(), std::size_t{0});
  std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return points[a].y < points[b].y; });

  std::vector<std::size_t> active;
  std::size_t next = 0;
  for (std::size_t k : order) {
    const Point2& p = points[k];
    while (next < edges.size() && y_low(edges[next]) <= p.y) active.push_back(edges[next++]);
    std::erase_if(active, [&](std::size_t e) { return y_high(e) <= p.y; });
    bool in = false;
    for (std::size_t e : active) {
      const Point2& a = polygon[e];
      const Point2& b = polygon[(e + 1) % n];
      if (p.x < (b.x - a.x) * (p.y - a.y) / (b.y - a.y) + a.x) in = !in;
    }
    inside[k] = in;
  }
  return inside;
}

TubeFold find_tube_folds(const std::vector<Point2>& lower, std::uint32_t lower_base, const std::vector<Point2>& upper,
                         std::uint32_t upper_base, const SlabMesh& mesh, std::size_t first_triangle,
                         double tolerance_mm) {
  TubeFold fold;
  const std::vector<bool> lower_in_upper = points_in_polygon(lower, upper);
  const std::vector<bool> upper_in_lower = points_in_polygon(upper, lower);
  for (std::size_t t = first_triangle; t < mesh.triangles.size(); ++t) {
    // A tube triangle has one rung that is new to it: the one from the
    // vertex on its own to the later vertex of the pair; checking every
    // lower-upper edge visits each rung twice, which is harmless.
    const auto& tri = mesh.triangles[t];
    for (int k = 0; k < 3; ++k) {
      const VertexRef a = tri[static_cast<std::size_t>(k)], b = tri[static_cast<std::size_t>((k + 1) % 3)];
      if (tag_of(a) == tag_of(b)) continue;
      const VertexRef low = tag_of(a) == k_lower_vertex ? a : b;
      const VertexRef high = tag_of(a) == k_lower_vertex ? b : a;
      if (tag_of(low) != k_lower_vertex || tag_of(high) != k_upper_vertex) continue;
      const std::size_t i = index_of(low) - lower_base, j = index_of(high) - upper_base;
      if (i >= lower.size() || j >= upper.size()) continue;
      const double dx = upper[j].x - lower[i].x, dy = upper[j].y - lower[i].y;
      const double length = std::hypot(dx, dy);
      const double at_lower = wrong_way(into_material(lower, i, dx, dy), lower_in_upper[i]);
      const double at_upper = wrong_way(into_material(upper, j, -dx, -dy), upper_in_lower[j]);
      const double worst = std::max(at_lower, at_upper);
      if (worst > tolerance_mm && worst > 0.25 * length) {
        ++fold.rungs;
        if (worst > fold.worst_mm) fold.worst_mm = worst, fold.where = lower[i];
      }
    }
  }
  return fold;
}

}  // namespace lamina::reconstruct
