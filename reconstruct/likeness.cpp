// GCC 12 at -O1 with the sanitizers sees a false "may be used
// uninitialized" inside CGAL's Epic_converter (a std::pair of a Line_2); the
// code is CGAL's, not ours.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif

#include "reconstruct/likeness.hpp"

#include <algorithm>
#include <cmath>
#include <iterator>
#include <list>
#include <optional>

#include <CGAL/Boolean_set_operations_2.h>
#include <CGAL/Exact_predicates_exact_constructions_kernel.h>
#include <CGAL/Polygon_set_2.h>
#include <CGAL/Polygon_with_holes_2.h>

#include "reconstruct/containment.hpp"
#include "reconstruct/polygon_util.hpp"
#include "reconstruct/segment_index.hpp"

namespace lamina::reconstruct {
namespace {

using Kernel = CGAL::Exact_predicates_exact_constructions_kernel;
using Polygon = CGAL::Polygon_2<Kernel>;
using PolygonWithHoles = CGAL::Polygon_with_holes_2<Kernel>;
using PolygonSet = CGAL::Polygon_set_2<Kernel>;

Polygon to_polygon(const std::vector<Point2>& points, double dx, double dy, bool want_ccw) {
  Polygon polygon;
  for (const Point2& p : points) polygon.push_back(Kernel::Point_2(p.x + dx, p.y + dy));
  if ((polygon.orientation() == CGAL::COUNTERCLOCKWISE) != want_ccw) polygon.reverse_orientation();
  return polygon;
}

PolygonSet to_set(const std::vector<Region>& regions, double dx = 0, double dy = 0) {
  PolygonSet set;
  for (const Region& region : regions) {
    PolygonWithHoles pwh(to_polygon(region.outer, dx, dy, true));
    for (const auto& hole : region.holes) pwh.add_hole(to_polygon(hole, dx, dy, false));
    set.join(pwh);
  }
  return set;
}

double area_of(const PolygonSet& set) {
  std::list<PolygonWithHoles> parts;
  set.polygons_with_holes(std::back_inserter(parts));
  double area = 0;
  for (const PolygonWithHoles& p : parts) {
    area += CGAL::to_double(p.outer_boundary().area());
    for (auto h = p.holes_begin(); h != p.holes_end(); ++h) area += CGAL::to_double(h->area());  // holes are CW: negative
  }
  return area;
}

BoundingBox box_of(const std::vector<Region>& regions) {
  BoundingBox box;
  for (const Region& r : regions) box.add(bounding_box(r.outer));
  return box;
}

// |A n B| by Green's theorem on the overlay of the two boundaries: the
// boundary of A n B is made of the pieces of each boundary that lie inside
// the other region, so the shoelace sum over those pieces is its area. This
// is exact up to the rounding of the crossing points and linear in the
// input; it needs boundaries in general position (crossings only), and
// returns nothing otherwise so that CGAL's booleans decide.
std::optional<double> overlay_intersection_area(const std::vector<Region>& first, const std::vector<Region>& second,
                                                double dx, double dy) {
  // Material on the left of every loop: outer walls CCW, holes CW.
  std::vector<std::vector<Point2>> loops_a, loops_b;
  auto add_loops = [](const std::vector<Region>& regions, double ox, double oy, std::vector<std::vector<Point2>>& loops) {
    for (const Region& r : regions) {
      for (std::size_t k = 0; k <= r.holes.size(); ++k) {
        std::vector<Point2> loop = k == 0 ? r.outer : r.holes[k - 1];
        for (Point2& p : loop) p.x += ox, p.y += oy;
        if ((signed_area(loop) > 0) != (k == 0)) std::reverse(loop.begin(), loop.end());
        loops.push_back(std::move(loop));
      }
    }
  };
  add_loops(first, 0, 0, loops_a);
  add_loops(second, dx, dy, loops_b);
  std::vector<Segment> sa, sb;
  for (std::size_t k = 0; k < loops_a.size(); ++k) append_segments(loops_a[k], static_cast<std::uint32_t>(k), sa);
  for (std::size_t k = 0; k < loops_b.size(); ++k) append_segments(loops_b[k], static_cast<std::uint32_t>(k), sb);
  struct Cut {
    double t;
    Point2 p;
  };
  std::vector<std::vector<Cut>> cuts_a(sa.size()), cuts_b(sb.size());
  for (const auto& [i, j] : near_pairs(sa, sb, 0.0)) {
    const SegmentRelation r = relate(sa[i].a, sa[i].b, sb[j].a, sb[j].b);
    if (r == SegmentRelation::kDisjoint) continue;
    if (r != SegmentRelation::kCross) return std::nullopt;
    const Point2 p = crossing_point(sa[i].a, sa[i].b, sb[j].a, sb[j].b);
    auto param = [](const Segment& s, const Point2& q) {
      const double ex = s.b.x - s.a.x, ey = s.b.y - s.a.y;
      return ((q.x - s.a.x) * ex + (q.y - s.a.y) * ey) / (ex * ex + ey * ey);
    };
    cuts_a[i].push_back({param(sa[i], p), p});
    cuts_b[j].push_back({param(sb[j], p), p});
  }
  const Point2 origin = first.empty() || first[0].outer.empty() ? Point2{} : first[0].outer[0];
  // Even-odd over all loops of the other side, through one strip structure
  // per side: linear in the points however many loops there are.
  auto pointers = [](const std::vector<std::vector<Point2>>& loops) {
    std::vector<const std::vector<Point2>*> out;
    for (const auto& loop : loops) out.push_back(&loop);
    return out;
  };
  const LoopContainment in_a(pointers(loops_a)), in_b(pointers(loops_b));
  auto inside = [&](const Point2& p, const std::vector<std::vector<Point2>>& loops) {
    return (&loops == &loops_a ? in_a : in_b).inside_odd(p);
  };
  // Sum over the loops of one side of the pieces inside the other side.
  auto sum = [&](const std::vector<std::vector<Point2>>& loops, const std::vector<Segment>& segments,
                 std::vector<std::vector<Cut>>& cuts, const std::vector<std::vector<Point2>>& other) {
    double twice = 0;
    std::size_t s = 0;
    for (const auto& loop : loops) {
      bool in = inside(loop[0], other);
      for (std::size_t e = 0; e < loop.size(); ++e, ++s) {
        auto& list = cuts[s];
        std::sort(list.begin(), list.end(), [](const Cut& x, const Cut& y) { return x.t < y.t; });
        Point2 from = segments[s].a;
        auto add = [&](const Point2& to) {
          if (in) twice += (from.x - origin.x) * (to.y - origin.y) - (to.x - origin.x) * (from.y - origin.y);
          from = to;
        };
        for (const Cut& c : list) {
          add(c.p);
          in = !in;
        }
        add(segments[s].b);
      }
    }
    return twice;
  };
  const double twice = sum(loops_a, sa, cuts_a, loops_b) + sum(loops_b, sb, cuts_b, loops_a);
  return std::max(0.0, 0.5 * twice);
}

Likeness measure_pair(const std::vector<Region>& first, const std::vector<Region>& second, double dx, double dy) {
  Likeness result;
  const RegionMeasures a = measure(first), b = measure(second);
  result.centroid_distance = std::hypot(a.centroid.x - b.centroid.x - dx, a.centroid.y - b.centroid.y - dy);
  BoundingBox shifted = box_of(second);
  shifted.x0 += dx, shifted.x1 += dx, shifted.y0 += dy, shifted.y1 += dy;
  if (!box_of(first).overlaps(shifted)) {
    result.union_area = a.area + b.area;
    result.first_only_area = a.area;
    result.second_only_area = b.area;
    return result;
  }
  // Boundaries that touch or run together (vertical faces of a part give
  // the same points on both levels) are not in general position: `second`
  // is moved by a tiny generic offset, which changes the area by about the
  // perimeter times the offset (1e-12 of the parts' size, more only if that
  // is still degenerate: far below what the IoU is used for), and the
  // overlay is tried again. CGAL's booleans decide
  // only if that fails too.
  std::optional<double> fast = overlay_intersection_area(first, second, dx, dy);
  if (!fast) {
    BoundingBox both = box_of(first);
    both.add(shifted);
    const double size = std::max({both.x1 - both.x0, both.y1 - both.y0, 1e-300});
    for (double scale : {1e-12, 1e-9, 1e-7}) {
      fast = overlay_intersection_area(first, second, dx + scale * size * 0.7548776662466927,
                                       dy + scale * size * 0.5698402909980532);
      if (fast) break;
    }
  }
  if (fast) {
    result.intersection_area = *fast;
  } else {
    const PolygonSet sa = to_set(first), sb = to_set(second, dx, dy);
    PolygonSet intersection = sa;
    intersection.intersection(sb);
    result.intersection_area = area_of(intersection);
  }
  result.union_area = a.area + b.area - result.intersection_area;
  result.first_only_area = a.area - result.intersection_area;
  result.second_only_area = b.area - result.intersection_area;
  result.iou = result.union_area > 0 ? result.intersection_area / result.union_area : 0;
  return result;
}

}  // namespace

RegionMeasures measure(const Region& region) noexcept {
  RegionMeasures m;
  const double outer = std::abs(signed_area(region.outer));
  Point2 c = centroid(region.outer);
  double mx = c.x * outer, my = c.y * outer;
  m.area = outer;
  m.perimeter = perimeter(region.outer);
  for (const auto& hole : region.holes) {
    const double a = std::abs(signed_area(hole));
    const Point2 h = centroid(hole);
    m.area -= a;
    mx -= h.x * a, my -= h.y * a;
    m.perimeter += perimeter(hole);
  }
  if (m.area > 0) m.centroid = {mx / m.area, my / m.area};
  else m.centroid = c;
  return m;
}

RegionMeasures measure(const std::vector<Region>& regions) noexcept {
  RegionMeasures total;
  double mx = 0, my = 0;
  for (const Region& r : regions) {
    const RegionMeasures m = measure(r);
    total.area += m.area;
    total.perimeter += m.perimeter;
    mx += m.centroid.x * m.area, my += m.centroid.y * m.area;
  }
  if (total.area > 0) total.centroid = {mx / total.area, my / total.area};
  return total;
}

Likeness likeness(const std::vector<Region>& first, const std::vector<Region>& second) {
  return measure_pair(first, second, 0, 0);
}

Likeness aligned_likeness(const std::vector<Region>& first, const std::vector<Region>& second) {
  const RegionMeasures a = measure(first), b = measure(second);
  return measure_pair(first, second, a.centroid.x - b.centroid.x, a.centroid.y - b.centroid.y);
}

}  // namespace lamina::reconstruct
