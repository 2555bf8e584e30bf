#pragma once
// Correspondence between the forests of two consecutive levels. A piece is
// an outer wall with its holes (a connected region of material). Two pieces
// of adjacent levels correspond when their material overlaps with positive
// area (boundary crossings and containment, decided with exact predicates;
// bounding boxes only reject). A C shape and a blob in its mouth overlap in
// boxes but not in area: they do not correspond. Pieces left alone on both
// sides are then paired by shape likeness after aligning centroids (a part
// that shifts sideways a lot between levels).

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
};

struct Correspondence {
  std::vector<Piece> lower, upper;
  std::vector<Group> groups;
};

Correspondence correspond(const Level& lower, const Level& upper, const CorrespondenceOptions& options = {});

}  // namespace lamina::reconstruct
