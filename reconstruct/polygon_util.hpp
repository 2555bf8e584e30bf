#pragma once
// Small polygon helpers shared inside reconstruct/ (plain doubles, no CGAL).

#include <algorithm>
#include <vector>

#include "reconstruct/geometry.hpp"

namespace lamina::reconstruct {

struct BoundingBox {
  double x0 = 0, y0 = 0, x1 = -1, y1 = -1;  ///< empty when x1 < x0
  bool empty() const noexcept { return x1 < x0; }
  bool contains(const BoundingBox& b) const noexcept {
    return x0 <= b.x0 && b.x1 <= x1 && y0 <= b.y0 && b.y1 <= y1;
  }
  bool overlaps(const BoundingBox& b) const noexcept {
    return !empty() && !b.empty() && x0 <= b.x1 && b.x0 <= x1 && y0 <= b.y1 && b.y0 <= y1;
  }
  void add(const BoundingBox& b) noexcept {
    if (b.empty()) return;
    if (empty()) { *this = b; return; }
    x0 = std::min(x0, b.x0), y0 = std::min(y0, b.y0), x1 = std::max(x1, b.x1), y1 = std::max(y1, b.y1);
  }
};

inline BoundingBox bounding_box(const std::vector<Point2>& points) noexcept {
  BoundingBox b;
  if (points.empty()) return b;
  b = {points[0].x, points[0].y, points[0].x, points[0].y};
  for (const Point2& p : points) {
    b.x0 = std::min(b.x0, p.x), b.y0 = std::min(b.y0, p.y);
    b.x1 = std::max(b.x1, p.x), b.y1 = std::max(b.y1, p.y);
  }
  return b;
}

/// Even-odd test; points on the boundary may go either way.
inline bool point_in_polygon(const Point2& p, const std::vector<Point2>& polygon) noexcept {
  bool inside = false;
  const std::size_t n = polygon.size();
  for (std::size_t i = 0, j = n - 1; i < n; j = i++) {
    const Point2& a = polygon[i];
    const Point2& b = polygon[j];
    if ((a.y > p.y) != (b.y > p.y) && p.x < (b.x - a.x) * (p.y - a.y) / (b.y - a.y) + a.x) inside = !inside;
  }
  return inside;
}

inline Point2 centroid(const std::vector<Point2>& polygon) noexcept {
  double cx = 0, cy = 0, twice = 0;
  const std::size_t n = polygon.size();
  if (n == 0) return {};
  const Point2 o = polygon[0];
  for (std::size_t i = 0; i < n; ++i) {
    const double ax = polygon[i].x - o.x, ay = polygon[i].y - o.y;
    const double bx = polygon[(i + 1) % n].x - o.x, by = polygon[(i + 1) % n].y - o.y;
    const double cross = ax * by - ay * bx;
    twice += cross;
    cx += (ax + bx) * cross;
    cy += (ay + by) * cross;
  }
  if (twice == 0) return o;
  return {o.x + cx / (3 * twice), o.y + cy / (3 * twice)};
}

}  // namespace lamina::reconstruct
