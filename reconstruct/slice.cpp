#include "reconstruct/slice.hpp"

#include <algorithm>
#include <cmath>
#include <iterator>
#include <limits>
#include <stdexcept>
#include <string>

#include <CGAL/Polygon_mesh_slicer.h>

#include "reconstruct/surface_mesh.hpp"

namespace lamina::reconstruct {

Slices slice_mesh(const TriangleMesh& mesh, const std::vector<double>& z_values) {
  for (double z : z_values)
    if (!std::isfinite(z)) throw std::invalid_argument("slice_mesh: a level height is not finite");
  const detail::SurfaceMesh surface = detail::to_surface_mesh(mesh);
  if (surface.number_of_faces() == 0) throw std::invalid_argument("slice_mesh: the mesh has no triangles");

  using Point3 = detail::Kernel::Point_3;
  using Polyline = std::vector<Point3>;
  const CGAL::Polygon_mesh_slicer<detail::SurfaceMesh, detail::Kernel> slicer(surface);
  Slices slices;
  slices.contours.levels.reserve(z_values.size());
  std::vector<Polyline> polylines;
  for (double z : z_values) {
    polylines.clear();
    slicer(detail::Kernel::Plane_3(0, 0, 1, -z), std::back_inserter(polylines));
    RawLevel level;
    level.z = z;
    bool open_here = false;
    for (const Polyline& polyline : polylines) {
      if (polyline.size() < 2 || polyline.front() != polyline.back()) {
        ++slices.open_polylines;
        open_here = true;
        continue;
      }
      RawContour contour;
      contour.points.reserve(polyline.size() - 1);
      for (std::size_t i = 0; i + 1 < polyline.size(); ++i) {
        const Point2 p{polyline[i].x(), polyline[i].y()};
        if (contour.points.empty() || !(contour.points.back() == p)) contour.points.push_back(p);
      }
      while (contour.points.size() > 1 && contour.points.back() == contour.points.front()) contour.points.pop_back();
      level.contours.push_back(std::move(contour));
    }
    if (open_here) slices.open_levels.push_back(z);
    slices.contours.levels.push_back(std::move(level));
  }
  return slices;
}

std::vector<double> generic_levels(const TriangleMesh& mesh, std::size_t count) {
  if (count == 0) throw std::invalid_argument("generic_levels: at least one level is needed");
  if (mesh.vertices.empty()) throw std::invalid_argument("generic_levels: the mesh has no vertices");
  std::vector<double> heights;
  heights.reserve(mesh.vertices.size());
  for (const auto& v : mesh.vertices) heights.push_back(v.z);
  std::sort(heights.begin(), heights.end());
  heights.erase(std::unique(heights.begin(), heights.end()), heights.end());
  const double lo = heights.front(), hi = heights.back();
  if (!(hi > lo) || !std::isfinite(hi - lo)) throw std::invalid_argument("generic_levels: the mesh is flat in z");
  const double spacing = (hi - lo) / static_cast<double>(count);

  std::vector<double> levels;
  levels.reserve(count);
  for (std::size_t i = 0; i < count; ++i) {
    const double target = lo + (static_cast<double>(i) + 0.5) * spacing;
    // The nearest point to the target, in a gap between two consecutive
    // vertex heights, at least `clearance` from both; halve the clearance in
    // the (unlikely) case that no gap nearby is wide enough.
    const auto at = static_cast<std::ptrdiff_t>(std::lower_bound(heights.begin(), heights.end(), target) - heights.begin());
    double best = std::numeric_limits<double>::quiet_NaN();
    for (double clearance = spacing * 1e-3; std::isnan(best) && clearance > spacing * 1e-12; clearance /= 2) {
      double best_cost = std::numeric_limits<double>::infinity();
      const std::ptrdiff_t first = std::max<std::ptrdiff_t>(1, at - 64);
      const std::ptrdiff_t last = std::min<std::ptrdiff_t>(static_cast<std::ptrdiff_t>(heights.size()) - 1, at + 64);
      for (std::ptrdiff_t j = first; j <= last; ++j) {
        const double gap_lo = heights[static_cast<std::size_t>(j - 1)] + clearance;
        const double gap_hi = heights[static_cast<std::size_t>(j)] - clearance;
        if (gap_lo > gap_hi) continue;
        const double z = std::clamp(target, gap_lo, gap_hi);
        if (std::abs(z - target) < best_cost) {
          best_cost = std::abs(z - target);
          best = z;
        }
      }
    }
    if (std::isnan(best)) best = target;  // no usable gap: every height is a vertex height (not a real mesh)
    levels.push_back(best);
  }
  return levels;
}

}  // namespace lamina::reconstruct
