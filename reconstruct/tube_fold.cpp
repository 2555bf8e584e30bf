#include "reconstruct/tube_fold.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>

namespace lamina::reconstruct {
namespace {

// The corners of a contour (material on its left): unit directions of the
// edge into and out of each point, and whether the turn there is convex.
struct Corners {
  std::vector<Point2> in, out;
  std::vector<unsigned char> convex;
  explicit Corners(const std::vector<Point2>& c) : in(c.size()), out(c.size()), convex(c.size()) {
    const std::size_t n = c.size();
    for (std::size_t i = 0; i < n; ++i) {
      const Point2& a = c[i];
      const Point2& b = c[(i + 1) % n];
      const double length = std::hypot(b.x - a.x, b.y - a.y);
      out[i] = length > 0 ? Point2{(b.x - a.x) / length, (b.y - a.y) / length} : Point2{0, 0};
    }
    for (std::size_t i = 0; i < n; ++i) {
      in[i] = out[(i + n - 1) % n];
      convex[i] = in[i].x * out[i].y - in[i].y * out[i].x >= 0;
    }
  }
  // How far the rung d from point i runs into the material (positive) or
  // out of it (negative), square to the nearer wall at i: at a convex
  // corner d enters only between both edges' left sides, at a reflex corner
  // beside either. A rung along a wall gives 0, whatever the corner.
  double into_material(std::size_t i, double dx, double dy) const {
    const double left_of_in = in[i].x * dy - in[i].y * dx, left_of_out = out[i].x * dy - out[i].y * dx;
    return convex[i] ? std::min(left_of_in, left_of_out) : std::max(left_of_in, left_of_out);
  }
};

// How far the rung runs the wrong way: into its own material where the other
// level's region holds the point (it should leave), or out of it where it
// does not.
double wrong_way(double into, bool inside_other) { return inside_other ? into : -into; }

}  // namespace

std::vector<bool> points_in_polygon(const std::vector<Point2>& points, const std::vector<Point2>& polygon) {
  std::vector<bool> inside(points.size(), false);
  const std::size_t n = polygon.size();
  if (n < 3 || points.empty()) return inside;
  // Horizontal strips, each listing the edges whose y range meets it; an
  // edge crosses the line y = c for c in [y_low, y_high) (the half-open rule
  // of point_in_polygon, so each crossing counts once).
  double y0 = polygon[0].y, y1 = polygon[0].y;
  for (const Point2& p : polygon) y0 = std::min(y0, p.y), y1 = std::max(y1, p.y);
  if (!(y1 > y0)) return inside;
  const std::size_t strips = n;
  const double per_strip = static_cast<double>(strips) / (y1 - y0);
  auto strip_of = [&](double y) {
    const double s = std::floor((y - y0) * per_strip);
    return static_cast<std::size_t>(std::clamp(s, 0.0, static_cast<double>(strips - 1)));
  };
  std::vector<std::uint32_t> first(strips + 1, 0), edges;
  for (int pass = 0; pass < 2; ++pass) {
    std::vector<std::uint32_t> fill;
    if (pass == 1) {
      for (std::size_t k = 0; k < strips; ++k) first[k + 1] += first[k];
      edges.resize(first[strips]);
      fill.assign(first.begin(), first.end() - 1);
    }
    for (std::size_t e = 0; e < n; ++e) {
      const double ya = polygon[e].y, yb = polygon[(e + 1) % n].y;
      if (ya == yb) continue;
      for (std::size_t k = strip_of(std::min(ya, yb)), last = strip_of(std::max(ya, yb)); k <= last; ++k) {
        if (pass == 0) ++first[k + 1];
        else edges[fill[k]++] = static_cast<std::uint32_t>(e);
      }
    }
  }
  for (std::size_t k = 0; k < points.size(); ++k) {
    const Point2& p = points[k];
    if (p.y < y0 || p.y >= y1) continue;
    const std::size_t s = strip_of(p.y);
    bool in = false;
    for (std::uint32_t i = first[s]; i < first[s + 1]; ++i) {
      const Point2& a = polygon[edges[i]];
      const Point2& b = polygon[(edges[i] + 1) % n];
      if ((a.y > p.y) != (b.y > p.y) && p.x < (b.x - a.x) * (p.y - a.y) / (b.y - a.y) + a.x) in = !in;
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
  const Corners lower_corners(lower), upper_corners(upper);
  for (std::size_t t = first_triangle; t < mesh.triangles.size(); ++t) {
    // Each triangle of a tube has two rungs (edges between the levels), and
    // each rung is on two triangles: checking both is harmless.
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
      const double at_lower = wrong_way(lower_corners.into_material(i, dx, dy), lower_in_upper[i]);
      const double at_upper = wrong_way(upper_corners.into_material(j, -dx, -dy), upper_in_lower[j]);
      const double worst = std::max(at_lower, at_upper);
      // worst > tolerance and worst > a quarter of the rung's length
      if (worst > tolerance_mm && 16 * worst * worst > dx * dx + dy * dy) {
        ++fold.rungs;
        if (worst > fold.worst_mm) fold.worst_mm = worst, fold.where = lower[i];
      }
    }
  }
  return fold;
}

}  // namespace lamina::reconstruct
