#pragma once
// Every transition that is not a tube (birth, death, branch, merge,
// croissant-donut, hole birth/death, n:m) is built the same way, from the
// boolean algebra of the two regions, as an intermediate contour at
// mid-slab:
//
//        upper contours B  ─┐   walls of B, from mid-slab up to the upper level
//   z_mid ───  B\A (faces down) ─ A n B (no face) ─ A\B (faces up: the shelf)
//        lower contours A  ─┘   walls of A, from the lower level up to mid-slab
//
// The boundaries of A and B are overlaid at z_mid with their crossing
// points inserted in both (so the walls and the shelves share every edge)
// and the shelves are triangulated by the constrained Delaunay
// triangulation of the overlay (reconstruct/cap.hpp). The solid is
// A x [z_lower, z_mid] u B x [z_mid, z_upper]: its boundary is a closed,
// oriented 2-manifold whatever the counts, the pieces of other groups never
// meet it (material of one level is disjoint), and every vertex lies on a
// contour moved at most half a spacing in z.

#include <cstddef>
#include <cstdint>
#include <vector>

#include "reconstruct/level.hpp"
#include "reconstruct/slab_mesh.hpp"

namespace lamina::reconstruct {

struct BranchResult {
  double lower_only_area = 0;    ///< |A \ B|, mm^2
  double upper_only_area = 0;    ///< |B \ A|
  double common_area = 0;        ///< |A n B|
  std::size_t added_vertices = 0;  ///< numeric trouble in the overlay (should be 0)
};

/// Appends the group's triangles to `out`. `lower_base[c]` / `upper_base[c]`
/// is the first vertex index of contour c in its level.
BranchResult build_branch(const Level& lower, const std::vector<std::size_t>& lower_contours,
                          const std::vector<std::uint32_t>& lower_base, const Level& upper,
                          const std::vector<std::size_t>& upper_contours, const std::vector<std::uint32_t>& upper_base,
                          SlabMesh& out);

}  // namespace lamina::reconstruct
