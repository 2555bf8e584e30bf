#pragma once
// Planar sections of a mesh: the contours a perfect probe would find. Used to
// prove the reconstruction on real meshes and by the tools that write
// contour files from a mesh.

#include <cstddef>
#include <vector>

#include "reconstruct/contour_set.hpp"
#include "reconstruct/mesh.hpp"

namespace lamina::reconstruct {

struct Slices {
  ContourSet contours;              ///< one level per requested z, in the order given; closed contours only
  std::size_t open_polylines = 0;   ///< sections left out because they do not close (the mesh has a boundary there)
  std::vector<double> open_levels;  ///< the z of each level that had one
};

/// Sections of `mesh` by the planes z = z_values[i], with CGAL's
/// Polygon_mesh_slicer (exact predicates). Each closed polyline becomes a
/// contour (its repeated end point dropped); open ones are counted, not kept.
/// Throws std::invalid_argument for a mesh without triangles or a non-finite z.
Slices slice_mesh(const TriangleMesh& mesh, const std::vector<double>& z_values);

/// `count` increasing heights spread evenly over the mesh's z extent, one per
/// slab of height h = extent / count at its middle (zmin + (i + 1/2) h), then
/// moved as little as possible to stay at least h / 1000 away from any vertex
/// height (a generic level: no vertex, edge or face lies in it).
/// Throws std::invalid_argument for an empty or flat mesh or count == 0.
std::vector<double> generic_levels(const TriangleMesh& mesh, std::size_t count);

}  // namespace lamina::reconstruct
