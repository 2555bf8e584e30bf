#pragma once
// Internal to reconstruct/*.cpp (it includes CGAL): a TriangleMesh as the
// halfedge mesh CGAL's algorithms (slicer, distances) take. Not a public header.

#include <cstddef>
#include <vector>

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Polygon_mesh_processing/orient_polygon_soup.h>
#include <CGAL/Polygon_mesh_processing/polygon_soup_to_polygon_mesh.h>
#include <CGAL/Surface_mesh.h>

#include "reconstruct/mesh.hpp"

namespace lamina::reconstruct::detail {

using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using SurfaceMesh = CGAL::Surface_mesh<Kernel::Point_3>;

/// The same triangles as a halfedge mesh. Triangles with a repeated index are
/// dropped; non-manifold vertices and edges are split apart (the geometry is
/// unchanged), and orientations are kept where they are consistent.
inline SurfaceMesh to_surface_mesh(const TriangleMesh& mesh) {
  std::vector<Kernel::Point_3> points;
  points.reserve(mesh.vertices.size());
  for (const auto& v : mesh.vertices) points.emplace_back(v.x, v.y, v.z);
  std::vector<std::vector<std::size_t>> faces;
  faces.reserve(mesh.triangles.size());
  for (const auto& t : mesh.triangles) {
    if (t[0] == t[1] || t[1] == t[2] || t[0] == t[2]) continue;
    faces.push_back({t[0], t[1], t[2]});
  }
  CGAL::Polygon_mesh_processing::orient_polygon_soup(points, faces);
  SurfaceMesh result;
  CGAL::Polygon_mesh_processing::polygon_soup_to_polygon_mesh(points, faces, result);
  return result;
}

}  // namespace lamina::reconstruct::detail
