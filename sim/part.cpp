#include "sim/part.hpp"

#include <CGAL/AABB_face_graph_triangle_primitive.h>
#include <CGAL/AABB_traits.h>
#include <CGAL/AABB_tree.h>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/IO/polygon_soup_io.h>
#include <CGAL/Polygon_mesh_processing/connected_components.h>
#include <CGAL/Polygon_mesh_processing/measure.h>
#include <CGAL/Polygon_mesh_processing/orient_polygon_soup.h>
#include <CGAL/Polygon_mesh_processing/orientation.h>
#include <CGAL/Polygon_mesh_processing/polygon_soup_to_polygon_mesh.h>
#include <CGAL/Polygon_mesh_processing/repair_polygon_soup.h>
#include <CGAL/Polygon_mesh_processing/triangulate_faces.h>
#include <CGAL/Side_of_triangle_mesh.h>
#include <CGAL/Surface_mesh.h>
#include <spdlog/spdlog.h>

#include <cmath>
#include <filesystem>
#include <limits>

#include "reconstruct/orient_outward.hpp"
#include "sim/part_spec.hpp"
#include "sim/primitives.hpp"

namespace lamina::sim {

namespace PMP = CGAL::Polygon_mesh_processing;
using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using Point = Kernel::Point_3;
using SurfaceMesh = CGAL::Surface_mesh<Point>;
using Primitive = CGAL::AABB_face_graph_triangle_primitive<SurfaceMesh>;
using Tree = CGAL::AABB_tree<CGAL::AABB_traits<Kernel, Primitive>>;
using Polygon = std::vector<std::size_t>;

struct Part::Impl {
  SurfaceMesh surface;
  TriangleMesh mesh;
  PartReport report;
  Box3 box;
  std::unique_ptr<Tree> tree;
  std::unique_ptr<CGAL::Side_of_triangle_mesh<SurfaceMesh, Kernel>> side;
  ProbeTree probe_tree;
};

namespace {

Point to_point(Vec3 v) { return {v.x, v.y, v.z}; }
Vec3 to_vec(const Point& p) { return {p.x(), p.y(), p.z()}; }

std::unique_ptr<Part::Impl> build(std::vector<Point> points, std::vector<Polygon> polygons, const PartOptions& options,
                                  std::string source) {
  auto impl = std::make_unique<Part::Impl>();
  PartReport& report = impl->report;
  report.source = source;
  report.input_points = points.size();
  report.input_polygons = polygons.size();
  if (polygons.empty()) throw PartError(source + ": no polygons: not a mesh");
  if (!(options.scale > 0) || !std::isfinite(options.scale))
    throw PartError(source + ": --scale must be a positive number");
  for (const Polygon& polygon : polygons)
    for (std::size_t index : polygon)
      if (index >= points.size()) throw PartError(source + ": a polygon refers to a point that does not exist");
  for (const Point& p : points)
    if (!std::isfinite(p.x()) || !std::isfinite(p.y()) || !std::isfinite(p.z()))
      throw PartError(source + ": a point has a non-finite coordinate");

  // Polygon soup repair: merge duplicate points, drop degenerate and duplicate polygons.
  PMP::repair_polygon_soup(points, polygons);
  if (points.size() != report.input_points) {
    report.merged_points = report.input_points - std::min(report.input_points, points.size());
    report.notes.push_back(std::to_string(report.merged_points) + " duplicate or unused points merged");
  }
  if (polygons.size() != report.input_polygons) {
    report.removed_polygons = report.input_polygons - std::min(report.input_polygons, polygons.size());
    report.notes.push_back(std::to_string(report.removed_polygons) + " degenerate or duplicate polygons removed");
  }
  if (polygons.empty()) throw PartError(source + ": nothing left after removing degenerate polygons");

  // Consistent orientation across each component.
  const std::vector<Polygon> before = polygons;
  const std::size_t points_before = points.size();
  if (!PMP::orient_polygon_soup(points, polygons))
    report.notes.push_back(std::to_string(points.size() - points_before) +
                           " non-manifold points duplicated to orient the soup");
  if (polygons != before) {
    report.reoriented = true;
    report.notes.push_back("polygons flipped to a consistent orientation");
  }

  SurfaceMesh& surface = impl->surface;
  PMP::polygon_soup_to_polygon_mesh(points, polygons, surface);
  if (!CGAL::is_triangle_mesh(surface)) {
    PMP::triangulate_faces(surface);
    report.notes.push_back("polygons triangulated");
  }
  std::size_t border_edges = 0;
  for (const auto h : surface.halfedges())
    if (surface.is_border(h)) ++border_edges;
  report.closed = border_edges == 0;
  if (!report.closed) {
    const std::string message = source + ": the mesh is not closed (" + std::to_string(border_edges) +
                                " border edges): it does not bound a volume, so a probe cannot tell inside from "
                                "outside; close its holes or pass --allow-open";
    if (!options.allow_open) {
      if (options.logger) options.logger->error("{}", message);
      throw PartError(message);
    }
    if (options.logger) options.logger->warn("{} (accepted: --allow-open)", message);
  } else {
    if (reconstruct::orient_outward(surface)) {
      report.reoriented = true;
      report.notes.push_back("orientation reversed so that normals point out of the material");
    }
  }
  report.repaired = report.merged_points > 0 || report.removed_polygons > 0 || report.reoriented ||
                    points.size() != points_before;

  // Scale, then place the bounding-box bottom centre.
  CGAL::Bbox_3 raw = PMP::bbox(surface);
  Vec3 shift{0, 0, 0};
  if (options.place) {
    const double s = options.scale;
    shift = {options.place->x - s * (raw.xmin() + raw.xmax()) / 2, options.place->y - s * (raw.ymin() + raw.ymax()) / 2,
             options.place->z - s * raw.zmin()};
  }
  for (const auto v : surface.vertices()) {
    const Point& p = surface.point(v);
    surface.point(v) = Point(options.scale * p.x() + shift.x, options.scale * p.y() + shift.y,
                             options.scale * p.z() + shift.z);
  }
  const CGAL::Bbox_3 box = PMP::bbox(surface);
  impl->box = Box3{{box.xmin(), box.ymin(), box.zmin()}, {box.xmax(), box.ymax(), box.zmax()}};

  // Plain copy for probe physics and callers.
  std::vector<std::uint32_t> index(surface.number_of_vertices() + surface.number_of_removed_vertices());
  for (const auto v : surface.vertices()) {
    index[v] = static_cast<std::uint32_t>(impl->mesh.vertices.size());
    impl->mesh.vertices.push_back(to_vec(surface.point(v)));
  }
  for (const auto f : surface.faces()) {
    const auto h = surface.halfedge(f);
    impl->mesh.triangles.push_back(
        {index[surface.source(h)], index[surface.target(h)], index[surface.target(surface.next(h))]});
  }
  report.vertices = impl->mesh.vertices.size();
  report.triangles = impl->mesh.triangles.size();

  impl->tree = std::make_unique<Tree>(faces(surface).first, faces(surface).second, surface);
  impl->tree->build();
  impl->tree->accelerate_distance_queries();
  if (report.closed) impl->side = std::make_unique<CGAL::Side_of_triangle_mesh<SurfaceMesh, Kernel>>(surface);
  impl->probe_tree = ProbeTree(impl->mesh);

  if (options.logger) {
    for (const auto& note : report.notes) options.logger->info("{}: repaired: {}", source, note);
    options.logger->info("{}: {} triangles, bounding box [{:.3f}, {:.3f}, {:.3f}] - [{:.3f}, {:.3f}, {:.3f}] mm", source,
                         report.triangles, impl->box.min.x, impl->box.min.y, impl->box.min.z, impl->box.max.x,
                         impl->box.max.y, impl->box.max.z);
  }
  return impl;
}

}  // namespace

Part::Part(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Part::~Part() = default;

std::shared_ptr<const Part> Part::load(const std::string& object, const PartOptions& options) {
  PartSpec spec;
  try {
    spec = parse_part_spec(object);
  } catch (const PartSpecError& e) {
    throw PartError(e.what());
  }
  if (spec.kind == PartSpec::Kind::primitive) {
    TriangleMesh mesh;
    try {
      mesh = make_primitive(spec);
    } catch (const PartSpecError& e) {
      throw PartError(object + ": " + e.what());
    }
    return from_mesh(mesh, options, object);
  }
  std::error_code ec;
  if (!std::filesystem::is_regular_file(spec.name, ec))
    throw PartError(spec.name + ": no such mesh file (give an OFF, PLY, STL or OBJ file, or a primitive such as sphere:25)");
  std::vector<Point> points;
  std::vector<Polygon> polygons;
  bool read = false;
  try {
    read = CGAL::IO::read_polygon_soup(spec.name, points, polygons, CGAL::parameters::verbose(false));
  } catch (const std::exception& e) {
    throw PartError(spec.name + ": cannot read the mesh: " + e.what());
  }
  if (!read || polygons.empty())
    throw PartError(spec.name + ": cannot read a mesh from this file (OFF, PLY, STL or OBJ, by extension)");
  return std::shared_ptr<const Part>(new Part(build(std::move(points), std::move(polygons), options, spec.name)));
}

std::shared_ptr<const Part> Part::from_mesh(const TriangleMesh& soup, const PartOptions& options, std::string source) {
  std::vector<Point> points;
  points.reserve(soup.vertices.size());
  for (const Vec3& v : soup.vertices) points.push_back(to_point(v));
  std::vector<Polygon> polygons;
  polygons.reserve(soup.triangles.size());
  for (const auto& t : soup.triangles) polygons.push_back({t[0], t[1], t[2]});
  return std::shared_ptr<const Part>(new Part(build(std::move(points), std::move(polygons), options, std::move(source))));
}

const TriangleMesh& Part::mesh() const noexcept { return impl_->mesh; }
const PartReport& Part::report() const noexcept { return impl_->report; }
Box3 Part::bounding_box() const noexcept { return impl_->box; }
bool Part::closed() const noexcept { return impl_->report.closed; }
const ProbeTree& Part::probe_tree() const noexcept { return impl_->probe_tree; }

bool Part::inside(Vec3 p) const {
  if (!impl_->side) return false;
  return (*impl_->side)(to_point(p)) == CGAL::ON_BOUNDED_SIDE;
}

double Part::distance(Vec3 p) const { return std::sqrt(impl_->tree->squared_distance(to_point(p))); }

Vec3 Part::closest_point(Vec3 p) const { return to_vec(impl_->tree->closest_point(to_point(p))); }

bool Part::intersects_segment(Vec3 a, Vec3 b) const {
  if (a == b) return false;
  return impl_->tree->do_intersect(Kernel::Segment_3(to_point(a), to_point(b)));
}

bool Part::intersects_triangle(Vec3 a, Vec3 b, Vec3 c) const {
  const Kernel::Triangle_3 triangle(to_point(a), to_point(b), to_point(c));
  if (triangle.is_degenerate()) return false;
  return impl_->tree->do_intersect(triangle);
}

}  // namespace lamina::sim
