#pragma once
// Orienting a closed CGAL surface mesh so that its normals point out of the
// material: shared by the simulated machine's part (sim/part.cpp) and the
// inspection's nominal (reconstruct/nominal.cpp), which both take meshes as
// CAD tools export them. Header-only and CGAL-only: include it from the .cpp
// files that already use CGAL, never from a header the rest of the tree sees.

#include <cmath>
#include <cstddef>

#include <CGAL/Polygon_mesh_processing/connected_components.h>
#include <CGAL/Polygon_mesh_processing/orientation.h>

namespace lamina::reconstruct {

/// The signed volume of a triangle mesh: positive when it is outward oriented
/// (for a closed one; an open mesh's is only a sum of signed tetrahedra).
template <class SurfaceMesh>
double signed_volume(const SurfaceMesh& mesh) {
  double sum = 0;
  for (const auto f : mesh.faces()) {
    const auto h = mesh.halfedge(f);
    const auto& a = mesh.point(mesh.source(h));
    const auto& b = mesh.point(mesh.target(h));
    const auto& c = mesh.point(mesh.target(mesh.next(h)));
    sum += CGAL::scalar_product(a - CGAL::ORIGIN, CGAL::cross_product(b - CGAL::ORIGIN, c - CGAL::ORIGIN));
  }
  return sum / 6.0;
}

/// Orients a closed triangle mesh outward; whether any face was flipped.
/// One body: the extreme-vertex test of is_outward_oriented is enough.
/// Several (nested) bodies need CGAL's volume nesting, which costs more.
template <class SurfaceMesh>
bool orient_outward(SurfaceMesh& surface) {
  namespace PMP = CGAL::Polygon_mesh_processing;
  auto component = surface.template add_property_map<typename SurfaceMesh::Face_index, std::size_t>("f:component", 0).first;
  const std::size_t components = PMP::connected_components(surface, component);
  surface.remove_property_map(component);
  const double before = signed_volume(surface);
  if (components == 1) {
    if (!PMP::is_outward_oriented(surface)) PMP::reverse_face_orientations(surface);
  } else {
    PMP::orient_to_bound_a_volume(surface);
  }
  const double after = signed_volume(surface);
  return std::abs(after - before) > 1e-9 * std::abs(after);
}

}  // namespace lamina::reconstruct
