#pragma once
// Small plane geometry for the planner: points and polygons in level-plane
// coordinates (mm), plain doubles.

#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>
#include <vector>

#include "reconstruct/geometry.hpp"
#include "reconstruct/polygon_util.hpp"

namespace lamina::daemon::plane {

using reconstruct::Point2;

inline Point2 operator+(Point2 a, Point2 b) { return {a.x + b.x, a.y + b.y}; }
inline Point2 operator-(Point2 a, Point2 b) { return {a.x - b.x, a.y - b.y}; }
inline Point2 operator*(double k, Point2 a) { return {k * a.x, k * a.y}; }
inline double dot(Point2 a, Point2 b) { return a.x * b.x + a.y * b.y; }
inline double cross(Point2 a, Point2 b) { return a.x * b.y - a.y * b.x; }
inline double norm(Point2 a) { return std::hypot(a.x, a.y); }
inline double distance(Point2 a, Point2 b) { return norm(a - b); }
inline Point2 unit(Point2 a) {
  const double n = norm(a);
  return n > 1e-12 ? Point2{a.x / n, a.y / n} : Point2{1, 0};
}
inline Point2 rotate(Point2 a, double radians) {
  const double c = std::cos(radians), s = std::sin(radians);
  return {c * a.x - s * a.y, s * a.x + c * a.y};
}
/// 90 degrees counter-clockwise.
inline Point2 left(Point2 a) { return {-a.y, a.x}; }

inline double distance_to_segment(Point2 p, Point2 a, Point2 b) {
  const Point2 d = b - a;
  const double len2 = dot(d, d);
  const double t = len2 > 0 ? std::clamp(dot(p - a, d) / len2, 0.0, 1.0) : 0.0;
  return distance(p, a + t * d);
}

/// Twice the signed area (positive: counter-clockwise).
inline double twice_area(const std::vector<Point2>& polygon) {
  double a = 0;
  for (std::size_t i = 0, j = polygon.size() - 1; i < polygon.size(); j = i++) a += cross(polygon[j], polygon[i]);
  return polygon.size() < 3 ? 0 : a;
}

inline double perimeter(const std::vector<Point2>& polygon, bool closed = true) {
  double length = 0;
  for (std::size_t i = 1; i < polygon.size(); ++i) length += distance(polygon[i - 1], polygon[i]);
  if (closed && polygon.size() > 2) length += distance(polygon.back(), polygon.front());
  return length;
}

inline bool inside(Point2 p, const std::vector<Point2>& polygon) {
  return polygon.size() >= 3 && reconstruct::point_in_polygon(p, polygon);
}

/// Distance from p to the closed polygon's boundary.
inline double distance_to_polygon(Point2 p, const std::vector<Point2>& polygon) {
  double best = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0, j = polygon.size() - 1; i < polygon.size(); j = i++)
    best = std::min(best, distance_to_segment(p, polygon[j], polygon[i]));
  return best;
}

/// Parameters t in (0, 1) where the segment a->b crosses the closed polygon's edges.
inline std::vector<double> crossings(Point2 a, Point2 b, const std::vector<Point2>& polygon) {
  std::vector<double> ts;
  const Point2 d = b - a;
  for (std::size_t i = 0, j = polygon.size() - 1; i < polygon.size(); j = i++) {
    const Point2 p = polygon[j], q = polygon[i], e = q - p;
    const double denominator = cross(d, e);
    if (std::abs(denominator) < 1e-15) continue;
    const double t = cross(p - a, e) / denominator;
    const double s = cross(p - a, d) / denominator;
    if (t > 0 && t < 1 && s >= 0 && s < 1) ts.push_back(t);
  }
  std::sort(ts.begin(), ts.end());
  return ts;
}

/// True when the segment a->b passes within `margin` of the polygon or inside it.
inline bool segment_meets(Point2 a, Point2 b, const std::vector<Point2>& polygon, double margin) {
  if (polygon.size() < 3) return false;
  if (inside(a, polygon) || inside(b, polygon) || !crossings(a, b, polygon).empty()) return true;
  if (margin <= 0) return false;
  for (std::size_t i = 0, j = polygon.size() - 1; i < polygon.size(); j = i++) {
    // Segment-segment distance: the closer of the four endpoint distances (no crossing here).
    if (distance_to_segment(polygon[i], a, b) < margin || distance_to_segment(a, polygon[j], polygon[i]) < margin ||
        distance_to_segment(b, polygon[j], polygon[i]) < margin)
      return true;
  }
  return false;
}

/// The parts of the line a->b (parameters along it, mm from a) inside the polygon.
inline std::vector<std::pair<double, double>> inside_spans(Point2 a, Point2 b, const std::vector<Point2>& polygon) {
  std::vector<std::pair<double, double>> spans;
  const double length = distance(a, b);
  if (polygon.size() < 3 || length <= 0) return spans;
  std::vector<double> ts{0.0};
  for (double t : crossings(a, b, polygon)) ts.push_back(t);
  ts.push_back(1.0);
  for (std::size_t k = 0; k + 1 < ts.size(); ++k) {
    const double mid = 0.5 * (ts[k] + ts[k + 1]);
    if (ts[k + 1] - ts[k] > 1e-12 && inside(a + mid * (b - a), polygon)) spans.emplace_back(ts[k] * length, ts[k + 1] * length);
  }
  return spans;
}

/// Removes `cut` (sorted or not) from the spans.
inline std::vector<std::pair<double, double>> subtract(const std::vector<std::pair<double, double>>& spans,
                                                       std::vector<std::pair<double, double>> cut) {
  std::sort(cut.begin(), cut.end());
  std::vector<std::pair<double, double>> out;
  for (auto [lo, hi] : spans) {
    double at = lo;
    for (const auto& [c0, c1] : cut) {
      if (c1 <= at || c0 >= hi) continue;
      if (c0 > at) out.emplace_back(at, c0);
      at = std::max(at, c1);
      if (at >= hi) break;
    }
    if (at < hi) out.emplace_back(at, hi);
  }
  return out;
}

/// Convex hull (counter-clockwise, Andrew's monotone chain).
inline std::vector<Point2> convex_hull(std::vector<Point2> points) {
  std::sort(points.begin(), points.end(), [](Point2 a, Point2 b) { return a.x < b.x || (a.x == b.x && a.y < b.y); });
  points.erase(std::unique(points.begin(), points.end()), points.end());
  if (points.size() < 3) return points;
  std::vector<Point2> hull(2 * points.size());
  std::size_t k = 0;
  for (std::size_t i = 0; i < points.size(); ++i) {
    while (k >= 2 && cross(hull[k - 1] - hull[k - 2], points[i] - hull[k - 2]) <= 0) --k;
    hull[k++] = points[i];
  }
  for (std::size_t i = points.size() - 1, t = k + 1; i-- > 0;) {
    while (k >= t && cross(hull[k - 1] - hull[k - 2], points[i] - hull[k - 2]) <= 0) --k;
    hull[k++] = points[i];
  }
  hull.resize(k - 1);
  return hull;
}

}  // namespace lamina::daemon::plane
