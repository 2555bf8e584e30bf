#include "reconstruct/likeness.hpp"

#include <cmath>
#include <iterator>
#include <list>

#include <CGAL/Boolean_set_operations_2.h>
#include <CGAL/Exact_predicates_exact_constructions_kernel.h>
#include <CGAL/Polygon_set_2.h>
#include <CGAL/Polygon_with_holes_2.h>

#include "reconstruct/polygon_util.hpp"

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
  const PolygonSet sa = to_set(first), sb = to_set(second, dx, dy);
  PolygonSet intersection = sa;
  intersection.intersection(sb);
  result.intersection_area = area_of(intersection);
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
