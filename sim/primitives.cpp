#include "sim/primitives.hpp"

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Polygon_mesh_processing/corefinement.h>
#include <CGAL/Surface_mesh.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <string>
#include <unordered_map>

namespace lamina::sim {

namespace {

using Triangle = std::array<std::uint32_t, 3>;

Vec3 normalised(Vec3 v) {
  const double n = std::sqrt(v.x * v.x + v.y * v.y + v.z * v.z);
  return {v.x / n, v.y / n, v.z / n};
}

/// Largest gap between the unit sphere and the flat triangles (at their interiors).
double sphere_deviation(const TriangleMesh& unit) {
  double worst = 0;
  for (const auto& t : unit.triangles) {
    const Vec3 a = unit.vertices[t[0]], b = unit.vertices[t[1]], c = unit.vertices[t[2]];
    const Vec3 u{b.x - a.x, b.y - a.y, b.z - a.z}, v{c.x - a.x, c.y - a.y, c.z - a.z};
    const Vec3 n = normalised({u.y * v.z - u.z * v.y, u.z * v.x - u.x * v.z, u.x * v.y - u.y * v.x});
    const double plane_distance = n.x * a.x + n.y * a.y + n.z * a.z;  // distance of the plane from the centre
    worst = std::max(worst, 1.0 - plane_distance);
  }
  return worst;
}

TriangleMesh icosahedron() {
  const double g = (1.0 + std::sqrt(5.0)) / 2.0;
  TriangleMesh mesh;
  for (const Vec3& v : {Vec3{-1, g, 0}, Vec3{1, g, 0}, Vec3{-1, -g, 0}, Vec3{1, -g, 0}, Vec3{0, -1, g},
                        Vec3{0, 1, g}, Vec3{0, -1, -g}, Vec3{0, 1, -g}, Vec3{g, 0, -1}, Vec3{g, 0, 1},
                        Vec3{-g, 0, -1}, Vec3{-g, 0, 1}})
    mesh.vertices.push_back(normalised(v));
  mesh.triangles = {{0, 11, 5}, {0, 5, 1},  {0, 1, 7},   {0, 7, 10}, {0, 10, 11}, {1, 5, 9}, {5, 11, 4},
                    {11, 10, 2}, {10, 7, 6}, {7, 1, 8},  {3, 9, 4},  {3, 4, 2},   {3, 2, 6}, {3, 6, 8},
                    {3, 8, 9},  {4, 9, 5},  {2, 4, 11}, {6, 2, 10}, {8, 6, 7},   {9, 8, 1}};
  return mesh;
}

/// One 4:1 subdivision, new vertices pushed onto the unit sphere.
TriangleMesh subdivide(const TriangleMesh& mesh) {
  TriangleMesh out;
  out.vertices = mesh.vertices;
  out.triangles.reserve(mesh.triangles.size() * 4);
  std::unordered_map<std::uint64_t, std::uint32_t> midpoints;
  auto midpoint = [&](std::uint32_t i, std::uint32_t j) {
    const std::uint64_t key = (std::uint64_t{std::min(i, j)} << 32) | std::max(i, j);
    const auto found = midpoints.find(key);
    if (found != midpoints.end()) return found->second;
    const Vec3 a = out.vertices[i], b = out.vertices[j];
    out.vertices.push_back(normalised({a.x + b.x, a.y + b.y, a.z + b.z}));
    const auto index = static_cast<std::uint32_t>(out.vertices.size() - 1);
    midpoints.emplace(key, index);
    return index;
  };
  for (const auto& t : mesh.triangles) {
    const std::uint32_t ab = midpoint(t[0], t[1]), bc = midpoint(t[1], t[2]), ca = midpoint(t[2], t[0]);
    out.triangles.push_back({t[0], ab, ca});
    out.triangles.push_back({t[1], bc, ab});
    out.triangles.push_back({t[2], ca, bc});
    out.triangles.push_back({ab, bc, ca});
  }
  return out;
}

using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using SurfaceMesh = CGAL::Surface_mesh<Kernel::Point_3>;

SurfaceMesh to_surface_mesh(const TriangleMesh& mesh) {
  SurfaceMesh out;
  std::vector<SurfaceMesh::Vertex_index> index;
  index.reserve(mesh.vertices.size());
  for (const Vec3& v : mesh.vertices) index.push_back(out.add_vertex({v.x, v.y, v.z}));
  for (const auto& t : mesh.triangles) out.add_face(index[t[0]], index[t[1]], index[t[2]]);
  return out;
}

TriangleMesh from_surface_mesh(const SurfaceMesh& mesh) {
  TriangleMesh out;
  std::vector<std::uint32_t> index(mesh.number_of_vertices() + mesh.number_of_removed_vertices());
  for (const auto v : mesh.vertices()) {
    index[v] = static_cast<std::uint32_t>(out.vertices.size());
    const auto& p = mesh.point(v);
    out.vertices.push_back({p.x(), p.y(), p.z()});
  }
  for (const auto f : mesh.faces()) {
    Triangle t{};
    int k = 0;
    for (const auto v : CGAL::vertices_around_face(mesh.halfedge(f), mesh)) {
      if (k < 3) t[static_cast<std::size_t>(k)] = index[v];
      ++k;
    }
    if (k == 3) out.triangles.push_back(t);
  }
  return out;
}

}  // namespace

unsigned circle_segments(double radius_mm, double tolerance_mm) {
  // Sagitta of a chord spanning angle a: r (1 - cos(a / 2)).
  const double ratio = std::clamp(1.0 - tolerance_mm / radius_mm, -1.0, 1.0);
  const double angle = 2.0 * std::acos(ratio);
  double n = angle > 0 ? std::ceil(2.0 * std::numbers::pi / angle) : 4096.0;
  n = std::clamp(n, 16.0, 4096.0);
  auto segments = static_cast<unsigned>(n);
  return (segments + 3) / 4 * 4;
}

TriangleMesh make_sphere(double radius_mm, double tolerance_mm) {
  TriangleMesh unit = icosahedron();
  for (int level = 0; level < 7 && sphere_deviation(unit) * radius_mm > tolerance_mm; ++level) unit = subdivide(unit);
  for (Vec3& v : unit.vertices) v = Vec3{v.x * radius_mm, v.y * radius_mm, v.z * radius_mm + radius_mm};
  return unit;
}

TriangleMesh make_box(double x_mm, double y_mm, double z_mm) {
  const double hx = x_mm / 2, hy = y_mm / 2;
  TriangleMesh mesh;
  // Corner i: bit 0 = +x, bit 1 = +y, bit 2 = +z.
  for (int i = 0; i < 8; ++i)
    mesh.vertices.push_back({(i & 1) ? hx : -hx, (i & 2) ? hy : -hy, (i & 4) ? z_mm : 0.0});
  mesh.triangles = {{0, 2, 3}, {0, 3, 1},   // bottom (-z)
                    {4, 5, 7}, {4, 7, 6},   // top (+z)
                    {0, 1, 5}, {0, 5, 4},   // -y
                    {2, 6, 7}, {2, 7, 3},   // +y
                    {0, 4, 6}, {0, 6, 2},   // -x
                    {1, 3, 7}, {1, 7, 5}};  // +x
  return mesh;
}

TriangleMesh make_cylinder(double radius_mm, double height_mm, double tolerance_mm) {
  const unsigned n = circle_segments(radius_mm, tolerance_mm);
  TriangleMesh mesh;
  for (unsigned i = 0; i < n; ++i) {
    const double a = 2.0 * std::numbers::pi * i / n;
    mesh.vertices.push_back({radius_mm * std::cos(a), radius_mm * std::sin(a), 0.0});
    mesh.vertices.push_back({radius_mm * std::cos(a), radius_mm * std::sin(a), height_mm});
  }
  const auto bottom_centre = static_cast<std::uint32_t>(mesh.vertices.size());
  mesh.vertices.push_back({0, 0, 0});
  mesh.vertices.push_back({0, 0, height_mm});
  const std::uint32_t top_centre = bottom_centre + 1;
  for (unsigned i = 0; i < n; ++i) {
    const std::uint32_t b0 = 2 * i, t0 = 2 * i + 1, b1 = 2 * ((i + 1) % n), t1 = b1 + 1;
    mesh.triangles.push_back({b0, b1, t1});
    mesh.triangles.push_back({b0, t1, t0});
    mesh.triangles.push_back({bottom_centre, b1, b0});
    mesh.triangles.push_back({top_centre, t0, t1});
  }
  return mesh;
}

TriangleMesh make_torus(double major_mm, double minor_mm, double tolerance_mm) {
  if (minor_mm >= major_mm)
    throw PartSpecError("torus:R,r needs r < R (got R=" + std::to_string(major_mm) + ", r=" + std::to_string(minor_mm) +
                        ")");
  const unsigned nu = circle_segments(major_mm + minor_mm, tolerance_mm / 2);
  const unsigned nv = circle_segments(minor_mm, tolerance_mm / 2);
  TriangleMesh mesh;
  mesh.vertices.reserve(std::size_t{nu} * nv);
  for (unsigned i = 0; i < nu; ++i) {
    const double u = 2.0 * std::numbers::pi * i / nu;
    for (unsigned j = 0; j < nv; ++j) {
      const double v = 2.0 * std::numbers::pi * j / nv;
      const double ring = major_mm + minor_mm * std::cos(v);
      mesh.vertices.push_back({ring * std::cos(u), ring * std::sin(u), minor_mm + minor_mm * std::sin(v)});
    }
  }
  auto at = [&](unsigned i, unsigned j) { return static_cast<std::uint32_t>((i % nu) * nv + (j % nv)); };
  for (unsigned i = 0; i < nu; ++i)
    for (unsigned j = 0; j < nv; ++j) {
      mesh.triangles.push_back({at(i, j), at(i + 1, j), at(i + 1, j + 1)});
      mesh.triangles.push_back({at(i, j), at(i + 1, j + 1), at(i, j + 1)});
    }
  return mesh;
}

TriangleMesh make_double_torus(double major_mm, double minor_mm, double tolerance_mm) {
  TriangleMesh one = make_torus(major_mm, minor_mm, tolerance_mm);
  const double offset = (2 * major_mm + minor_mm) / 2;
  TriangleMesh two = one;
  for (Vec3& v : one.vertices) v.x -= offset;
  for (Vec3& v : two.vertices) v.x += offset;
  SurfaceMesh a = to_surface_mesh(one), b = to_surface_mesh(two), fused;
  if (!CGAL::Polygon_mesh_processing::corefine_and_compute_union(a, b, fused))
    throw PartSpecError("double-torus: the union of the two tori failed");
  return from_surface_mesh(fused);
}

TriangleMesh make_primitive(const PartSpec& spec) {
  const auto& p = spec.parameters;
  auto need = [&](std::size_t n) {
    if (p.size() != n)
      throw PartSpecError(spec.name + " takes " + std::to_string(n) + " parameters, got " + std::to_string(p.size()));
  };
  if (spec.name == "sphere") return need(1), make_sphere(p[0]);
  if (spec.name == "box") return need(3), make_box(p[0], p[1], p[2]);
  if (spec.name == "cylinder") return need(2), make_cylinder(p[0], p[1]);
  if (spec.name == "torus") return need(2), make_torus(p[0], p[1]);
  if (spec.name == "double-torus") return need(2), make_double_torus(p[0], p[1]);
  throw PartSpecError("unknown primitive '" + spec.name + "' (sphere, box, cylinder, torus, double-torus)");
}

}  // namespace lamina::sim
