#pragma once
// Degenerate cases of the seed paper, reported per level or slab with what
// the daemon can do about them (DESIGN.md section 1: adaptive refinement).

#include <string>

namespace lamina::reconstruct {

enum class WarningKind {
  kRepair,          ///< cleaning removed points (duplicates, collinear, spikes)
  kThinWall,        ///< two walls of a level closer than the thin-wall tolerance
  kPlateau,         ///< a level lies on (or very near) a flat face of the part
  kNonSimpleSlab,   ///< more than one critical point between two levels
  kNumeric,         ///< a boolean or triangulation hit a numerically degenerate case
};

enum class SuggestedAction {
  kNone,         ///< informational
  kShiftLevel,   ///< re-probe this level at a slightly different z (suggested_z)
  kInsertLevel,  ///< probe one more level between the two (suggested_z)
};

const char* to_string(WarningKind kind) noexcept;
const char* to_string(SuggestedAction action) noexcept;

struct Warning {
  WarningKind kind = WarningKind::kRepair;
  double z = 0;                  ///< level concerned (lower level for a slab)
  SuggestedAction action = SuggestedAction::kNone;
  double suggested_z = 0;        ///< where to probe, when action is not kNone
  std::string message;
};

}  // namespace lamina::reconstruct
