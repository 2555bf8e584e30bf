#include "reconstruct/geometry.hpp"

#include <cmath>
#include <cstddef>

namespace lamina::reconstruct {

double signed_area(const std::vector<Point2>& polygon) noexcept {
  const std::size_t n = polygon.size();
  if (n < 3) return 0.0;
  // Shoelace formula relative to the first vertex, which keeps the products
  // small for polygons far from the origin (machine coordinates are ~100 mm).
  const Point2 o = polygon[0];
  double twice = 0.0;
  for (std::size_t i = 1; i + 1 < n; ++i) {
    const double ax = polygon[i].x - o.x, ay = polygon[i].y - o.y;
    const double bx = polygon[i + 1].x - o.x, by = polygon[i + 1].y - o.y;
    twice += ax * by - ay * bx;
  }
  return 0.5 * twice;
}

double perimeter(const std::vector<Point2>& polygon) noexcept {
  const std::size_t n = polygon.size();
  if (n < 2) return 0.0;
  double length = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    const Point2& a = polygon[i];
    const Point2& b = polygon[(i + 1) % n];
    length += std::hypot(b.x - a.x, b.y - a.y);
  }
  return length;
}

}  // namespace lamina::reconstruct
