#pragma once
// Invariants of a skin: what every geometry test asserts and what the report
// prints (closed, manifold, oriented, free of self-intersections, topology).

#include <cstddef>
#include <cstdint>
#include <utility>
#include <vector>

#include "reconstruct/mesh.hpp"

namespace lamina::reconstruct {

struct MeshCheck {
  std::size_t vertices = 0, edges = 0, triangles = 0;
  std::size_t unreferenced_vertices = 0; ///< vertices no triangle uses
  std::size_t boundary_edges = 0;        ///< edges with one triangle
  std::size_t non_manifold_edges = 0;    ///< edges with more than two triangles
  std::size_t non_manifold_vertices = 0; ///< vertices whose link is not one fan
  std::size_t degenerate_triangles = 0;  ///< zero area or repeated index
  std::size_t self_intersections = 0;    ///< pairs of intersecting non-adjacent triangles
  std::size_t boundary_loops = 0;
  std::size_t components = 0;            ///< connected components (by shared edges)
  bool closed = false;                   ///< no boundary edges
  bool manifold = false;                 ///< no non-manifold edges or vertices
  bool oriented = false;                 ///< every interior edge used once in each direction
  bool outward = false;                  ///< closed and every component encloses positive volume
  long euler_characteristic = 0;         ///< V - E + F
  long genus = -1;                       ///< total genus when closed and manifold, else -1
  double area = 0;                       ///< mm^2
  double volume = 0;                     ///< mm^3, signed (positive for outward orientation)
};

/// Computes every field above. Uses CGAL inside for self-intersections.
MeshCheck check_mesh(const TriangleMesh& mesh);

/// Every field but self_intersections (left 0): the counts, orientation,
/// components, volume and topology, O(n log n) without the pairwise test
/// of triangles. For a skin, check_skin (skin.hpp) adds the self-
/// intersections its slabs counted as they were built.
MeshCheck check_mesh_topology(const TriangleMesh& mesh);

/// The pairs (i < j) of triangles that intersect other than along what they
/// share: the pairs MeshCheck::self_intersections counts (degenerate
/// triangles left out). Works on any soup, manifold or not; O(n log n) in
/// the triangles plus the pairs whose boxes meet.
std::vector<std::pair<std::uint32_t, std::uint32_t>> intersecting_triangles(const TriangleMesh& mesh);
/// The same pairs, only those with at least one triangle marked in `among`
/// (one flag per triangle): the others are not tested against each other.
std::vector<std::pair<std::uint32_t, std::uint32_t>> intersecting_triangles(const TriangleMesh& mesh,
                                                                            const std::vector<bool>& among);
/// The same, but two triangles with the same nonzero `sheet` (one label
/// per triangle) are not tested against each other: a sheet the caller has
/// shown cannot cross itself (a tube, see skin.cpp's tube_cannot_cross).
std::vector<std::pair<std::uint32_t, std::uint32_t>> intersecting_triangles(const TriangleMesh& mesh,
                                                                            const std::vector<bool>& among,
                                                                            const std::vector<std::uint32_t>& sheet);

/// Symmetric Hausdorff distance between two meshes, mm, sampled densely
/// enough to be within `precision_mm` of the true value.
double hausdorff_distance(const TriangleMesh& a, const TriangleMesh& b, double precision_mm);

}  // namespace lamina::reconstruct
