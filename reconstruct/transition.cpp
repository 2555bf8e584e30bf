#include "reconstruct/transition.hpp"

namespace lamina::reconstruct {

const char* to_string(TransitionKind kind) noexcept {
  switch (kind) {
    case TransitionKind::kTube: return "tube";
    case TransitionKind::kBirth: return "birth";
    case TransitionKind::kDeath: return "death";
    case TransitionKind::kBranch: return "branch";
    case TransitionKind::kMerge: return "merge";
    case TransitionKind::kHoleBirth: return "hole-birth";
    case TransitionKind::kHoleDeath: return "hole-death";
    case TransitionKind::kCroissantDonut: return "croissant-donut";
    case TransitionKind::kComplex: return "n:m";
  }
  return "unknown";
}

int euler_change(TransitionKind kind) noexcept {
  switch (kind) {
    case TransitionKind::kTube: return 0;
    case TransitionKind::kBirth:
    case TransitionKind::kDeath:
    case TransitionKind::kHoleBirth:
    case TransitionKind::kHoleDeath: return 1;
    case TransitionKind::kBranch:
    case TransitionKind::kMerge:
    case TransitionKind::kCroissantDonut: return -1;
    case TransitionKind::kComplex: return 0;
  }
  return 0;
}

// Pieces and holes that differ by exactly one critical point are a simple
// transition; anything else is n:m (several critical points, ambiguous).
TransitionKind classify(const GroupShape& s) noexcept {
  const std::size_t unmatched = s.lower_unmatched_holes + s.upper_unmatched_holes;
  const bool holes_clean = s.holes_one_to_one && unmatched == 0;
  // A piece may be born or die with holes (the flat bottom of a standing
  // torus between two levels): still one birth or death.
  if (s.lower_pieces == 0 && s.upper_pieces == 1) return TransitionKind::kBirth;
  if (s.lower_pieces == 1 && s.upper_pieces == 0) return TransitionKind::kDeath;
  if (s.lower_pieces == 1 && s.upper_pieces == 1) {
    if (holes_clean) return TransitionKind::kTube;
    if (s.holes_one_to_one && unmatched == 1) {
      if (!s.unmatched_hole_covered) return TransitionKind::kCroissantDonut;
      return s.upper_unmatched_holes == 1 ? TransitionKind::kHoleBirth : TransitionKind::kHoleDeath;
    }
    return TransitionKind::kComplex;
  }
  if (holes_clean && s.lower_pieces == 1 && s.upper_pieces == 2) return TransitionKind::kBranch;
  if (holes_clean && s.lower_pieces == 2 && s.upper_pieces == 1) return TransitionKind::kMerge;
  return TransitionKind::kComplex;
}

}  // namespace lamina::reconstruct
