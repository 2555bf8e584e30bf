#pragma once
// Transitions (Morse theory, height = level coordinate): the kind of each
// connected group of the correspondence between two consecutive levels.

#include <cstddef>
#include <vector>

namespace lamina::reconstruct {

enum class TransitionKind {
  kTube,            ///< 1:1 outer wall, holes 1:1: no critical point
  kBirth,           ///< a piece of material starts (a minimum, 0-handle)
  kDeath,           ///< a piece of material ends (a maximum, 2-handle)
  kBranch,          ///< 1 piece below, 2 above (a 1-handle)
  kMerge,           ///< 2 pieces below, 1 above (a 1-handle)
  kHoleBirth,       ///< a hole starts over material (the floor of a cup)
  kHoleDeath,       ///< a hole ends under material (the ceiling of a cavity)
  kCroissantDonut,  ///< a hole opens or closes through a concave wall (a 1-handle)
  kComplex,         ///< n:m, more than one critical point: ambiguous
};

const char* to_string(TransitionKind kind) noexcept;

/// Change of the Euler characteristic the transition brings (tube 0,
/// birth/death +1, branch/merge/croissant-donut -1); 0 for kComplex, which
/// has no implied value (see Transition::ambiguous).
int euler_change(TransitionKind kind) noexcept;

struct Transition {
  TransitionKind kind = TransitionKind::kTube;
  std::vector<std::size_t> lower_contours;  ///< indices into the lower level's contours
  std::vector<std::size_t> upper_contours;  ///< indices into the upper level's contours
  bool ambiguous = false;                   ///< true for kComplex
  double iou = 0;                           ///< intersection over union of the group's regions
  bool joined = false;                      ///< sections that do not overlap, joined across the slab
  double join_gap_mm = 0;                   ///< the largest gap of those joins, in plan
};

/// Classifies a group from its piece and hole counts (see transition.cpp).
struct GroupShape {
  std::size_t lower_pieces = 0, upper_pieces = 0;
  std::size_t matched_holes = 0;            ///< holes paired 1:1 across the slab
  std::size_t lower_unmatched_holes = 0, upper_unmatched_holes = 0;
  bool holes_one_to_one = true;             ///< no hole overlaps two holes
  bool unmatched_hole_covered = false;      ///< the single unmatched hole lies over the other level's material
};
TransitionKind classify(const GroupShape& shape) noexcept;

}  // namespace lamina::reconstruct
