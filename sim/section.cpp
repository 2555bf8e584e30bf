#include "sim/section.hpp"

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Polygon_mesh_slicer.h>
#include <CGAL/Surface_mesh.h>

#include <cmath>
#include <list>

#include "sim/part.hpp"

namespace lamina::sim {

namespace {
using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using SurfaceMesh = CGAL::Surface_mesh<Kernel::Point_3>;
using Slicer = CGAL::Polygon_mesh_slicer<SurfaceMesh, Kernel>;
}  // namespace

struct PartSlicer::Impl {
  SurfaceMesh mesh;
  std::unique_ptr<Slicer> slicer;
};

PartSlicer::PartSlicer(const Part& part) : impl_(std::make_unique<Impl>()) {
  const TriangleMesh& source = part.mesh();
  std::vector<SurfaceMesh::Vertex_index> index;
  index.reserve(source.vertices.size());
  for (const Vec3& v : source.vertices) index.push_back(impl_->mesh.add_vertex({v.x, v.y, v.z}));
  for (const auto& t : source.triangles) impl_->mesh.add_face(index[t[0]], index[t[1]], index[t[2]]);
  impl_->slicer = std::make_unique<Slicer>(impl_->mesh);
}

PartSlicer::~PartSlicer() = default;

std::vector<SectionCurve> PartSlicer::at(double level_mm) const {
  std::list<std::vector<Kernel::Point_3>> polylines;
  (*impl_->slicer)(Kernel::Plane_3(0, 0, 1, -level_mm), std::back_inserter(polylines));
  std::vector<SectionCurve> curves;
  for (const auto& polyline : polylines) {
    if (polyline.size() < 2) continue;
    SectionCurve curve;
    const auto& first = polyline.front();
    const auto& last = polyline.back();
    curve.closed = polyline.size() > 2 && first == last;
    const std::size_t n = curve.closed ? polyline.size() - 1 : polyline.size();
    curve.points.reserve(n);
    for (std::size_t i = 0; i < n; ++i) curve.points.push_back({polyline[i].x(), polyline[i].y(), level_mm});
    curves.push_back(std::move(curve));
  }
  return curves;
}

std::vector<SectionCurve> section(const Part& part, double level_mm) { return PartSlicer(part).at(level_mm); }

double curve_area(const SectionCurve& curve) noexcept {
  const auto& p = curve.points;
  double twice = 0;
  for (std::size_t i = 0; i < p.size(); ++i) {
    const auto& a = p[i];
    const auto& b = p[(i + 1) % p.size()];
    twice += a.x * b.y - b.x * a.y;
  }
  return std::abs(twice) / 2;
}

double curve_length(const SectionCurve& curve) noexcept {
  const auto& p = curve.points;
  if (p.size() < 2) return 0;
  double sum = 0;
  const std::size_t segments = curve.closed ? p.size() : p.size() - 1;
  for (std::size_t i = 0; i < segments; ++i) {
    const auto& a = p[i];
    const auto& b = p[(i + 1) % p.size()];
    sum += std::hypot(b.x - a.x, b.y - a.y, b.z - a.z);
  }
  return sum;
}

}  // namespace lamina::sim
