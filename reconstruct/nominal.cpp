#include "reconstruct/nominal.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <unordered_map>
#include <utility>

#include <CGAL/AABB_traits.h>
#include <CGAL/AABB_tree.h>
#include <CGAL/AABB_triangle_primitive.h>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Polygon_mesh_processing/connected_components.h>
#include <CGAL/Polygon_mesh_processing/orient_polygon_soup.h>
#include <CGAL/Polygon_mesh_processing/orientation.h>
#include <CGAL/Polygon_mesh_processing/polygon_soup_to_polygon_mesh.h>
#include <CGAL/Polygon_mesh_processing/repair_polygon_soup.h>
#include <CGAL/Simple_cartesian.h>
#include <CGAL/Surface_mesh.h>

#include "reconstruct/mesh_io.hpp"
#include "reconstruct/orient_outward.hpp"

namespace lamina::reconstruct {

namespace PMP = CGAL::Polygon_mesh_processing;

namespace {

// Repair and orientation need exact predicates; the closest-point queries
// are constructions in doubles either way, and the plain kernel is faster.
using Epick = CGAL::Exact_predicates_inexact_constructions_kernel;
using SurfaceMesh = CGAL::Surface_mesh<Epick::Point_3>;
using Fast = CGAL::Simple_cartesian<double>;
using Triangles = std::vector<Fast::Triangle_3>;
using Primitive = CGAL::AABB_triangle_primitive<Fast, Triangles::const_iterator>;
using Tree = CGAL::AABB_tree<CGAL::AABB_traits<Fast, Primitive>>;

Point3 sub(const Point3& a, const Point3& b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
Point3 add(const Point3& a, const Point3& b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
Point3 mul(double s, const Point3& a) { return {s * a.x, s * a.y, s * a.z}; }
double dot(const Point3& a, const Point3& b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
Point3 cross(const Point3& a, const Point3& b) {
  return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}
double norm(const Point3& a) { return std::sqrt(dot(a, a)); }
Point3 unit(const Point3& a) {
  const double n = norm(a);
  return n > 0 ? mul(1 / n, a) : Point3{0, 0, 0};
}

}  // namespace

struct Nominal::Impl {
  TriangleMesh mesh;
  NominalReport report;
  Box3 bounds;
  std::vector<Point3> face_normal;                 ///< unit, per triangle
  std::vector<std::array<Point3, 3>> edge_normal;  ///< per triangle, edge k = (v[k], v[k+1])
  std::vector<Point3> vertex_normal;               ///< angle-weighted, unit
  Triangles triangles;                             ///< the tree's: triangles with an area only
  std::vector<std::uint32_t> mesh_index;           ///< triangles[i] is mesh.triangles[mesh_index[i]]
  std::vector<std::int64_t> tree_index;            ///< the inverse; -1 for a triangle without area
  Tree tree;
  Point3 centroid;
  std::array<double, 9> covariance{};

  ClosestPoint answer(const Point3& p, const Fast::Point_3& q, Triangles::const_iterator id) const;
};

ClosestPoint Nominal::Impl::answer(const Point3& p, const Fast::Point_3& q, Triangles::const_iterator id) const {
  ClosestPoint out;
  out.triangle = mesh_index[static_cast<std::size_t>(id - triangles.begin())];
  out.point = {q.x(), q.y(), q.z()};
  const auto& t = mesh.triangles[out.triangle];
  const Point3& a = mesh.vertices[t[0]];
  const Point3& b = mesh.vertices[t[1]];
  const Point3& c = mesh.vertices[t[2]];
  // Barycentric coordinates of q: which feature it lies on.
  const Point3 v0 = sub(b, a), v1 = sub(c, a), v2 = sub(out.point, a);
  const double d00 = dot(v0, v0), d01 = dot(v0, v1), d11 = dot(v1, v1), d20 = dot(v2, v0), d21 = dot(v2, v1);
  const double denominator = d00 * d11 - d01 * d01;
  double w[3] = {1, 0, 0};
  if (denominator > 0) {
    w[1] = (d11 * d20 - d01 * d21) / denominator;
    w[2] = (d00 * d21 - d01 * d20) / denominator;
    w[0] = 1 - w[1] - w[2];
  }
  constexpr double k_on = 1e-7;  // a barycentric coordinate this small puts q on the opposite edge
  int zeros = 0, nonzero = -1, zero = -1;
  for (int k = 0; k < 3; ++k) {
    if (w[k] < k_on) ++zeros, zero = k;
    else nonzero = k;
  }
  if (zeros >= 2) {
    out.normal = vertex_normal[t[static_cast<std::size_t>(nonzero)]];
  } else if (zeros == 1) {
    // Zero weight at vertex k: q is on the edge (v[k+1], v[k+2]), which is edge k+1.
    out.normal = edge_normal[out.triangle][static_cast<std::size_t>((zero + 1) % 3)];
  } else {
    out.normal = face_normal[out.triangle];
  }
  if (dot(out.normal, out.normal) == 0) out.normal = face_normal[out.triangle];
  const Point3 d = sub(p, out.point);
  const double distance = norm(d);
  out.signed_distance = dot(d, out.normal) < 0 ? -distance : distance;
  return out;
}

Nominal::Nominal(const TriangleMesh& input, std::string source) : impl_(std::make_unique<Impl>()) {
  Impl& s = *impl_;
  NominalReport& report = s.report;
  report.input_vertices = input.vertices.size();
  report.input_triangles = input.triangles.size();
  if (input.triangles.empty()) throw InspectionError(source + ": the nominal has no faces");
  std::vector<Epick::Point_3> points;
  points.reserve(input.vertices.size());
  for (std::size_t i = 0; i < input.vertices.size(); ++i) {
    const auto& v = input.vertices[i];
    if (!std::isfinite(v.x) || !std::isfinite(v.y) || !std::isfinite(v.z))
      throw InspectionError(source + ": vertex " + std::to_string(i) + " has a coordinate that is not a finite number");
    points.emplace_back(v.x, v.y, v.z);
  }
  std::vector<std::vector<std::size_t>> polygons;
  polygons.reserve(input.triangles.size());
  for (std::size_t f = 0; f < input.triangles.size(); ++f) {
    const auto& t = input.triangles[f];
    for (std::uint32_t i : t)
      if (i >= points.size())
        throw InspectionError(source + ": face " + std::to_string(f) + " refers to vertex " + std::to_string(i) +
                              " of " + std::to_string(points.size()));
    polygons.push_back({t[0], t[1], t[2]});
  }

  // A CAD export is often a soup (STL repeats every vertex per face):
  // merge it, then orient it consistently and outward.
  PMP::repair_polygon_soup(points, polygons);
  if (polygons.empty()) throw InspectionError(source + ": no face with an area is left after removing degenerate ones");
  if (polygons.size() != input.triangles.size())
    report.notes.push_back(std::to_string(input.triangles.size() - polygons.size()) +
                           " degenerate or duplicate faces removed");
  const auto before = polygons;
  if (!PMP::orient_polygon_soup(points, polygons))
    report.notes.push_back("non-manifold points duplicated to orient the faces");
  if (polygons != before) report.notes.push_back("faces flipped to a consistent orientation");
  SurfaceMesh surface;
  PMP::polygon_soup_to_polygon_mesh(points, polygons, surface);
  std::size_t border = 0;
  for (const auto h : surface.halfedges()) border += surface.is_border(h);
  report.closed = border == 0;
  if (report.closed) {
    if (orient_outward(surface)) {
      report.reoriented = true;
      report.notes.push_back("faces flipped so that their normals point out of the material");
    }
  } else {
    report.notes.push_back("the nominal is open (" + std::to_string(border) +
                           " border edges): the sign of a deviation follows its faces' orientation");
  }

  TriangleMesh& mesh = s.mesh;
  std::vector<std::uint32_t> index(surface.number_of_vertices() + surface.number_of_removed_vertices());
  for (const auto v : surface.vertices()) {
    index[v] = static_cast<std::uint32_t>(mesh.vertices.size());
    const auto& p = surface.point(v);
    mesh.vertices.push_back({p.x(), p.y(), p.z()});
    s.bounds.add(mesh.vertices.back());
  }
  for (const auto f : surface.faces()) {
    auto h = surface.halfedge(f);
    const auto first = h;
    std::vector<std::uint32_t> corners;
    do {
      corners.push_back(index[surface.target(h)]);
      h = surface.next(h);
    } while (h != first);
    for (std::size_t k = 1; k + 1 < corners.size(); ++k) mesh.triangles.push_back({corners[0], corners[k], corners[k + 1]});
  }
  report.vertices = mesh.vertices.size();
  report.triangles = mesh.triangles.size();

  // Normals: per face, per edge (the sum of its faces' normals), per vertex
  // (weighted by the face's angle there); and the surface's moments.
  const std::size_t nt = mesh.triangles.size();
  s.face_normal.resize(nt);
  s.edge_normal.resize(nt);
  s.vertex_normal.assign(mesh.vertices.size(), {0, 0, 0});
  s.tree_index.assign(nt, -1);
  std::unordered_map<std::uint64_t, Point3> edge_sum;
  edge_sum.reserve(nt * 2);
  auto edge_key = [](std::uint32_t a, std::uint32_t b) {
    return (static_cast<std::uint64_t>(std::min(a, b)) << 32) | std::max(a, b);
  };
  double area = 0;
  Point3 first_moment{0, 0, 0};
  std::array<double, 9> second{};
  const double scale = std::max(s.bounds.diagonal(), 1e-9);
  for (std::size_t f = 0; f < nt; ++f) {
    const auto& t = mesh.triangles[f];
    const Point3& a = mesh.vertices[t[0]];
    const Point3& b = mesh.vertices[t[1]];
    const Point3& c = mesh.vertices[t[2]];
    const Point3 n = cross(sub(b, a), sub(c, a));
    const double twice_area = norm(n);
    s.face_normal[f] = unit(n);
    if (twice_area > 1e-14 * scale * scale) {
      s.tree_index[f] = static_cast<std::int64_t>(s.triangles.size());
      s.triangles.emplace_back(Fast::Point_3(a.x, a.y, a.z), Fast::Point_3(b.x, b.y, b.z), Fast::Point_3(c.x, c.y, c.z));
      s.mesh_index.push_back(static_cast<std::uint32_t>(f));
    }
    for (int k = 0; k < 3; ++k) {
      auto& sum = edge_sum[edge_key(t[k], t[(k + 1) % 3])];
      sum = add(sum, s.face_normal[f]);
      const Point3& p = mesh.vertices[t[k]];
      const Point3 e1 = unit(sub(mesh.vertices[t[(k + 1) % 3]], p));
      const Point3 e2 = unit(sub(mesh.vertices[t[(k + 2) % 3]], p));
      const double angle = std::acos(std::clamp(dot(e1, e2), -1.0, 1.0));
      s.vertex_normal[t[k]] = add(s.vertex_normal[t[k]], mul(angle, s.face_normal[f]));
    }
    // Moments of the triangle: integral of x and of x x^T over its area.
    const double A = 0.5 * twice_area;
    area += A;
    const Point3 sum_vertices = add(add(a, b), c);
    first_moment = add(first_moment, mul(A / 3, sum_vertices));
    const double v[4][3] = {{a.x, a.y, a.z}, {b.x, b.y, b.z}, {c.x, c.y, c.z}, {sum_vertices.x, sum_vertices.y, sum_vertices.z}};
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) {
        double m = 0;
        for (int k = 0; k < 4; ++k) m += v[k][i] * v[k][j];
        second[static_cast<std::size_t>(3 * i + j)] += A / 12 * m;
      }
  }
  if (s.triangles.empty()) throw InspectionError(source + ": the nominal has no face with an area");
  for (std::size_t f = 0; f < nt; ++f) {
    const auto& t = mesh.triangles[f];
    for (int k = 0; k < 3; ++k) s.edge_normal[f][static_cast<std::size_t>(k)] = unit(edge_sum[edge_key(t[k], t[(k + 1) % 3])]);
  }
  for (auto& n : s.vertex_normal) n = unit(n);
  report.area_mm2 = area;
  s.centroid = area > 0 ? mul(1 / area, first_moment) : Point3{};
  const double c[3] = {s.centroid.x, s.centroid.y, s.centroid.z};
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      s.covariance[static_cast<std::size_t>(3 * i + j)] = second[static_cast<std::size_t>(3 * i + j)] / area - c[i] * c[j];

  s.tree.insert(s.triangles.begin(), s.triangles.end());
  s.tree.build();
  s.tree.accelerate_distance_queries();
}

Nominal::~Nominal() = default;
Nominal::Nominal(Nominal&&) noexcept = default;
Nominal& Nominal::operator=(Nominal&&) noexcept = default;

Nominal Nominal::load(const std::filesystem::path& path) {
  TriangleMesh mesh;
  try {
    mesh = read_mesh_file(path);
  } catch (const MeshIoError& e) {
    throw InspectionError(e.what());
  }
  return Nominal(mesh, path.string());
}

const TriangleMesh& Nominal::mesh() const noexcept { return impl_->mesh; }
const NominalReport& Nominal::report() const noexcept { return impl_->report; }
const Box3& Nominal::bounds() const noexcept { return impl_->bounds; }
Point3 Nominal::surface_centroid() const noexcept { return impl_->centroid; }
std::array<double, 9> Nominal::surface_covariance() const noexcept { return impl_->covariance; }

ClosestPoint Nominal::closest(const Point3& p) const {
  const Fast::Point_3 q(p.x, p.y, p.z);
  const auto [point, id] = impl_->tree.closest_point_and_primitive(q);
  return impl_->answer(p, point, id);
}

ClosestPoint Nominal::closest(const Point3& p, const ClosestPoint& hint) const {
  const Impl& s = *impl_;
  if (hint.triangle >= s.tree_index.size() || s.tree_index[hint.triangle] < 0) return closest(p);
  const auto id = s.triangles.cbegin() + s.tree_index[hint.triangle];
  const Fast::Point_3 q(p.x, p.y, p.z);
  const auto [point, found] =
      s.tree.closest_point_and_primitive(q, std::make_pair(Fast::Point_3(hint.point.x, hint.point.y, hint.point.z), id));
  return s.answer(p, point, found);
}

TriangleMesh place_mesh(TriangleMesh mesh, const Point3& place) {
  Box3 box;
  for (const auto& v : mesh.vertices) box.add(v);
  if (box.empty) return mesh;
  const Point3 shift{place.x - 0.5 * (box.min.x + box.max.x), place.y - 0.5 * (box.min.y + box.max.y),
                     place.z - box.min.z};
  for (auto& v : mesh.vertices) v = add(v, shift);
  return mesh;
}

}  // namespace lamina::reconstruct
