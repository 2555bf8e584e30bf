#pragma once
// Caps and shelves: flat pieces of skin triangulated with CGAL's constrained
// Delaunay triangulation (inside cap.cpp), which keeps every contour edge
// and so respects holes and islands.
//
// The input is a set of closed loops over shared points, each labelled as a
// boundary of region A, of region B, or both. Faces are classified by
// crossing constraints from the outside (each A edge toggles "in A", each B
// edge "in B"), so nesting to any depth is handled. Loops that cross (the
// rounding of a crossing point, near-coincident walls) are split where they
// meet, not dropped: CapOutput reports the points added and the loops as
// triangulated, so the walls built on them share every edge. End caps use A only;
// the shelves of a slab use A = lower level, B = upper level.

#include <array>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "reconstruct/geometry.hpp"

namespace lamina::reconstruct {

struct CapLoop {
  std::vector<std::uint32_t> ids;  ///< indices into CapInput::points, implicitly closed
  bool in_a = true;                ///< boundary of region A
  bool in_b = false;               ///< boundary of region B
};

struct CapInput {
  std::vector<Point2> points;  ///< distinct positions
  std::vector<CapLoop> loops;
};

struct CapOutput {
  /// Triangles by state (bit 0: in A, bit 1: in B), counter-clockwise seen
  /// from +z, as indices into CapInput::points followed by added_points;
  /// none outside (state 0).
  std::array<std::vector<std::array<std::uint32_t, 3>>, 4> triangles;
  std::array<double, 4> area{};     ///< mm^2 per state
  std::size_t added_vertices = 0;   ///< points the triangulation had to add (numeric trouble)
  /// Those points: where two loop edges cross (or one runs through a point
  /// of another loop) the triangulation splits both; index
  /// CapInput::points.size() + k.
  std::vector<Point2> added_points;
  /// Per loop of CapInput::loops, per edge k (ids[k] -> ids[k + 1]): the
  /// points the triangulation put on it, in order from ids[k] (added ones,
  /// or points of other loops it runs through). Empty when none.
  std::vector<std::vector<std::vector<std::uint32_t>>> inserted;
};

CapOutput triangulate_regions(const CapInput& input);

}  // namespace lamina::reconstruct
