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
//
// Its topology is that of the overlay: each connected piece of A n B glues
// A's solid to B's. A thin wall tilted by more than its thickness (a blade)
// has sections on the two levels that lie side by side; where they still
// overlap at both ends (the root and the tip) the two glues close a loop
// around the slit between them: a handle the part does not have (rotor_small
// at 30 levels). Given the Euler characteristic the transition implies,
// build_branch keeps, for each pair of pieces of A and B, only their largest
// overlap as glue, and builds every other one as a gap a fraction of the
// spacing high around mid-slab (A's top below it, B's bottom above it, and
// rims where the other level's material goes on beyond a wall):
//
//            B wall |      B       | B wall
//   z_mid + g/2 ... |______________|           B's bottom over the piece
//              gap  |              |  rim
//   z_mid - g/2 ... |______________|  ...      A's top over the piece
//            A wall |      A       |
//
// The separated step is kept only if it has the implied Euler
// characteristic and is an oriented manifold; otherwise the plain one.

#include <cstddef>
#include <cstdint>
#include <optional>
#include <vector>

#include "reconstruct/level.hpp"
#include "reconstruct/slab_mesh.hpp"

namespace lamina::reconstruct {

struct BranchResult {
  double lower_only_area = 0;    ///< |A \ B|, mm^2
  double upper_only_area = 0;    ///< |B \ A|
  double common_area = 0;        ///< |A n B|
  std::size_t added_vertices = 0;  ///< numeric trouble in the overlay (should be 0)
  std::size_t separated_overlaps = 0;  ///< pieces of A n B built as a gap instead of glue
};

struct BranchOptions {
  /// Euler characteristic the group's surface must have (from its
  /// transition). When the plain step has a different one, extra overlap
  /// pieces are separated; kept only if that gives this value. Unset: the
  /// plain step, unchecked.
  std::optional<long> euler;
  double gap_fraction = 0.25;  ///< height of a separating gap, of the spacing
  /// Per entry of lower_contours / upper_contours (empty: none): where its
  /// points are moved at mid-slab, mm. A joined piece (correspondence.hpp)
  /// reaches the piece it joins this way: its walls lean from its level to
  /// the moved copy. No gap is separated in a group with a shift.
  std::vector<Point2> lower_shift, upper_shift;
};

/// V - E + F of out's triangles from `first_triangle` on (an annulus: 0).
long euler_characteristic(const SlabMesh& out, std::size_t first_triangle);

/// Appends the group's triangles to `out`. `lower_base[c]` / `upper_base[c]`
/// is the first vertex index of contour c in its level.
BranchResult build_branch(const Level& lower, const std::vector<std::size_t>& lower_contours,
                          const std::vector<std::uint32_t>& lower_base, const Level& upper,
                          const std::vector<std::size_t>& upper_contours, const std::vector<std::uint32_t>& upper_base,
                          SlabMesh& out, const BranchOptions& options = {});

}  // namespace lamina::reconstruct
