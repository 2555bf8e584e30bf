#include "daemon/stylus_compensation.hpp"

#include <cmath>
#include <optional>
#include <vector>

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


/// Where segments ab and cd cross properly (not at an end), as the parameter along ab.
std::optional<double> crossing(const Point2& a, const Point2& b, const Point2& c, const Point2& d) {
  const double rx = b.x - a.x, ry = b.y - a.y, sx = d.x - c.x, sy = d.y - c.y;
  const double den = rx * sy - ry * sx;
  if (std::fabs(den) < 1e-15) return std::nullopt;
  const double t = ((c.x - a.x) * sy - (c.y - a.y) * sx) / den;
  const double u = ((c.x - a.x) * ry - (c.y - a.y) * rx) / den;
  if (t <= 1e-12 || t >= 1 - 1e-12 || u <= 1e-12 || u >= 1 - 1e-12) return std::nullopt;
  return t;
}

/// A closed polyline cut into simple loops at its self-crossings: at a
/// crossing of edges i and j, the part between them becomes a loop of its
/// own and the rest another, both through the crossing point, until no
/// edges cross. O(n^2) per cut; contours are a few hundred points.
std::vector<std::vector<Point2>> simple_loops(std::vector<Point2> polygon) {
  std::vector<std::vector<Point2>> done, todo{std::move(polygon)};
  while (!todo.empty()) {
    std::vector<Point2> p = std::move(todo.back());
    todo.pop_back();
    const std::size_t n = p.size();
    bool cut = false;
    for (std::size_t i = 0; i < n && !cut && n >= 4; ++i)
      for (std::size_t j = i + 2; j < n && !cut; ++j) {
        if (i == 0 && j == n - 1) continue;  // adjacent through the closing edge
        const auto t = crossing(p[i], p[i + 1], p[j], p[(j + 1) % n]);
        if (!t) continue;
        const Point2 x{p[i].x + *t * (p[i + 1].x - p[i].x), p[i].y + *t * (p[i + 1].y - p[i].y)};
        std::vector<Point2> inner(p.begin() + static_cast<std::ptrdiff_t>(i + 1), p.begin() + static_cast<std::ptrdiff_t>(j + 1));
        inner.push_back(x);
        std::vector<Point2> outer(p.begin(), p.begin() + static_cast<std::ptrdiff_t>(i + 1));
        outer.push_back(x);
        outer.insert(outer.end(), p.begin() + static_cast<std::ptrdiff_t>(j + 1), p.end());
        todo.push_back(std::move(inner));
        todo.push_back(std::move(outer));
        cut = true;
      }
    if (!cut) done.push_back(std::move(p));
  }
  return done;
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
    // Where the material is narrower than the ball across (a neck between
    // two lobes, the ball path's inward corner between two branches nearer
    // than a diameter), the offsets of its two sides pass each other and the
    // offset crosses itself. Cut at the crossings: the loops turning the way
    // the ball path turns are surface; those turning the other way are
    // where the offset folded over (no material: the ball could not get in
    // there, so the surface there is not known from this level), and go.
    // A loop too small to hold three points collapses as above.
    bool kept_any = false;
    for (auto& loop : simple_loops(std::move(kept))) {
      const double area = reconstruct::signed_area(loop);
      if (loop.size() < 3 || (area > 0) != ccw || std::fabs(area) < 1e-9) {
        ++r.folds_removed;
        r.points_removed += loop.size();
        continue;
      }
      kept_any = true;
      out.contours.push_back({std::move(loop), 0});
    }
    if (!kept_any) ++r.contours_dropped;
  }
  return out;
}

}  // namespace lamina::daemon
