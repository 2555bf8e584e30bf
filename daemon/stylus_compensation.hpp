#pragma once
// Stylus compensation in the level plane: the hits are stylus ball centres,
// so the surface lies stylus_radius away from the assembled contour, toward
// the material, along the contour's normal.
//
// The material side of each contour comes from the probing directions of its
// hits (a touch happens moving toward the material); without them, from the
// contour's depth in the level's containment forest (even depth: an outer
// wall, material inside; odd: a hole, material outside).

#include "daemon/level_assembly.hpp"
#include "reconstruct/contour_set.hpp"

namespace lamina::daemon {

struct CompensationReport {
  std::size_t contours_from_directions = 0;  ///< material side taken from probing directions
  std::size_t contours_from_nesting = 0;     ///< material side taken from containment depth
  std::size_t points_removed = 0;            ///< offset points that folded back (concave cusps)
  std::size_t contours_dropped = 0;          ///< collapsed below three points
};

/// The surface contours of an assembled level. radius 0 returns the contours as they are.
reconstruct::RawLevel compensate_stylus(const AssembledLevel& level, double stylus_radius,
                                        CompensationReport* report = nullptr);

}  // namespace lamina::daemon
