#pragma once
// Correspondence between the forests of two consecutive levels. A piece is
// an outer wall with its holes (a connected region of material). Two pieces
// of adjacent levels correspond when their material overlaps with positive
// area (boundary crossings and containment, decided with exact predicates;
// bounding boxes only reject). A C shape and a blob in its mouth overlap in
// boxes but not in area: they do not correspond. Pieces left alone on both
// sides are then paired by shape likeness after aligning centroids (a part
// that shifts sideways a lot between levels).
//
// Joins (thin tilted features). A feature thinner than the spacing and
// tilted by more than its width per level has sections on neighbouring
// levels that do not overlap; likeness pairs congruent ones, but the tip of
// a horn, a toe or a tail (a small section beside a larger one) would be
// capped as a blob of its own. A piece still alone after the above is
// joined to the nearest piece of the other level when
//   - the gap between their regions (closest points, in plan) is at most
//     `join_reach_spacings` level spacings (tan 75 degrees, 3.73: what a
//     feature thinner than the spacing leaves between its sections when it
//     leans up to 75 degrees from the sweep normal), and
//   - the smaller of the two is at most `join_width_spacings` spacings wide
//     (its least width: a thin feature, or the tip of one; a wide section
//     beside another is no thin feature, and a C with a blob in its mouth
//     stays apart).
// A join of two pieces alone on both sides with the same number of holes is
// a tube between them; otherwise the joined piece's contours are moved by
// `Join::shift` at mid-slab, where they then overlap the piece they reach,
// and the group is built as a step whose walls from the piece's level lean
// over to the shifted copy (see branch.hpp). A piece alone whose nearest
// piece of the other level lies beyond the reach but within twice it (or
// within it but too wide, or whose shifted copy would meet something) is
// reported as a near miss.

#include <cstddef>
#include <utility>
#include <vector>

#include "reconstruct/level.hpp"
#include "reconstruct/transition.hpp"

namespace lamina::reconstruct {

struct Piece {
  std::size_t outer = 0;            ///< contour index of the outer wall
  std::vector<std::size_t> holes;   ///< contour indices of its holes
};

/// Pieces of a level, in forest order.
std::vector<Piece> pieces_of(const Level& level);

struct CorrespondenceOptions {
  double min_shape_iou = 0.5;       ///< centroid-aligned IoU needed to pair lonely pieces
  std::size_t shape_candidates = 8; ///< lonely pieces tried for each one, nearest centroids first
  double join_reach_spacings = 3.7320508075688772;  ///< largest gap of a join, in level spacings: tan 75 degrees (0: no joins)
  double join_width_spacings = 2.0; ///< widest the smaller section may be (least width), in level spacings
  /// Pieces never joined (lower side: first = true), e.g. because their join
  /// crossed something: they stay births or deaths.
  std::vector<std::pair<bool, std::size_t>> no_join;
};

/// A piece alone on its level joined to the nearest piece of the other one.
struct Join {
  bool lower = true;             ///< the joined piece is on the lower level
  std::size_t piece = 0;         ///< index into Correspondence::lower (or upper)
  std::size_t to = 0;            ///< the piece it reaches, on the other level
  double gap_mm = 0;             ///< closest distance between the two regions, in plan
  Point2 shift;                  ///< of its contours at mid-slab; (0, 0) for a tube
};

/// A piece alone whose nearest piece of the other level is beyond the join
/// reach (but within twice it), or too wide to join, or whose join would
/// meet something: left as a birth or death, reported.
struct NearMiss {
  bool lower = true;
  std::size_t piece = 0, to = 0;
  double gap_mm = 0;
  bool thin = false;             ///< the smaller is thin (false: too wide to be a thin feature)
  Point2 where;                  ///< the joined piece's closest point
};

/// One connected group of the correspondence graph and its transition.
struct Group {
  std::vector<std::size_t> lower_pieces, upper_pieces;      ///< indices into Correspondence::lower/upper
  std::vector<std::size_t> lower_contours, upper_contours;  ///< every contour of those pieces
  TransitionKind kind = TransitionKind::kTube;
  /// For kTube: the contour pairs (lower, upper) to tile, outer first.
  std::vector<std::pair<std::size_t, std::size_t>> tubes;
  bool by_shape = false;            ///< paired by centroid-aligned likeness (no overlap)
  double iou = 0;                   ///< of the group's regions, as placed
  std::vector<Join> joins;          ///< joins inside this group
  /// Per entry of lower_contours / upper_contours: its shift at mid-slab
  /// (a joined piece's; (0, 0) for all others). Empty when there is none.
  std::vector<Point2> lower_shift, upper_shift;
};

struct Correspondence {
  std::vector<Piece> lower, upper;
  std::vector<Group> groups;
  std::vector<NearMiss> near_misses;
};

Correspondence correspond(const Level& lower, const Level& upper, const CorrespondenceOptions& options = {});

}  // namespace lamina::reconstruct
