#include "daemon/stylus_compensation.hpp"

#include <cmath>

#include "reconstruct/geometry.hpp"

namespace lamina::daemon {

using reconstruct::Point2;

namespace {

bool inside(const Point2& p, const std::vector<Point2>& polygon) {
  bool in = false;
  for (std::size_t i = 0, j = polygon.size() - 1; i < polygon.size(); j = i++) {
    const Point2& a = polygon[i];
    const Point2& b = polygon[j];
    if ((a.y > p.y) != (b.y > p.y) && p.x < (b.x - a.x) * (p.y - a.y) / (b.y - a.y) + a.x) in = !in;
  }
  return in;
}

Point2 normalised(Point2 v) {
  const double len = std::hypot(v.x, v.y);
  return len > 1e-12 ? Point2{v.x / len, v.y / len} : Point2{0, 0};
}

}  // namespace

reconstruct::RawLevel compensate_stylus(const AssembledLevel& level, double stylus_radius,
                                        CompensationReport* report) {
  CompensationReport local;
  CompensationReport& r = report ? *report : local;
  reconstruct::RawLevel out;
  out.z = level.z;
  for (std::size_t c = 0; c < level.contours.size(); ++c) {
    const auto& contour = level.contours[c];
    const auto& p = contour.points;
    const std::size_t n = p.size();
    if (stylus_radius <= 0 || n < 3) {
      out.contours.push_back({p, 0});
      continue;
    }
    const bool ccw = reconstruct::signed_area(p) > 0;
    // Left normal of a CCW contour points inward. Per vertex: the normalised
    // sum of the two edge normals (left of each edge).
    std::vector<Point2> left(n);
    for (std::size_t i = 0; i < n; ++i) {
      const Point2& prev = p[(i + n - 1) % n];
      const Point2& next = p[(i + 1) % n];
      const Point2 e1 = normalised({p[i].x - prev.x, p[i].y - prev.y});
      const Point2 e2 = normalised({next.x - p[i].x, next.y - p[i].y});
      left[i] = normalised({-(e1.y + e2.y), e1.x + e2.x});
    }
    // Material side: +1 toward the left normal, -1 away from it.
    double vote = 0;
    for (std::size_t i = 0; i < n; ++i)
      vote += left[i].x * contour.toward_material[i].x + left[i].y * contour.toward_material[i].y;
    double side;
    if (std::fabs(vote) > 1e-6 * static_cast<double>(n)) {
      side = vote > 0 ? 1 : -1;
      ++r.contours_from_directions;
    } else {
      std::size_t depth = 0;
      for (std::size_t o = 0; o < level.contours.size(); ++o)
        if (o != c && level.contours[o].points.size() >= 3 && inside(p[0], level.contours[o].points)) ++depth;
      const bool material_inside = depth % 2 == 0;
      side = (material_inside == ccw) ? 1 : -1;  // CCW: inside is to the left
      ++r.contours_from_nesting;
    }
    std::vector<Point2> moved(n);
    for (std::size_t i = 0; i < n; ++i)
      moved[i] = {p[i].x + side * stylus_radius * left[i].x, p[i].y + side * stylus_radius * left[i].y};
    // Where the contour bends tighter than the radius, the offset folds back
    // on itself: drop points whose offset edge runs against the original one.
    std::vector<Point2> kept_src = p, kept = moved;
    for (bool removed = true; removed && kept.size() >= 3;) {
      removed = false;
      for (std::size_t i = 0; i < kept.size() && kept.size() >= 3; ++i) {
        const std::size_t j = (i + 1) % kept.size();
        const double along = (kept[j].x - kept[i].x) * (kept_src[j].x - kept_src[i].x) +
                             (kept[j].y - kept[i].y) * (kept_src[j].y - kept_src[i].y);
        if (along < 0) {
          kept.erase(kept.begin() + static_cast<std::ptrdiff_t>(j));
          kept_src.erase(kept_src.begin() + static_cast<std::ptrdiff_t>(j));
          ++r.points_removed;
          removed = true;
        }
      }
    }
    if (kept.size() < 3) {
      ++r.contours_dropped;
      continue;
    }
    out.contours.push_back({std::move(kept), 0});
  }
  return out;
}

}  // namespace lamina::daemon
