#pragma once
// Contours: the closed polygons of one level, cleaned and validated.
//
// Cleaning is a documented repair, reported in ContourRepairs:
//   - consecutive points closer than `tolerance_mm` are merged (duplicates);
//   - a point within `tolerance_mm` of the line through its neighbours and
//     between them is dropped (collinear);
//   - a point where the contour turns back on itself (a zero-width spike) is
//     dropped.
// Validation rejects, as an Error naming the level and the contour: NaN or
// infinite coordinates, fewer than 3 distinct points after cleaning (a point,
// collinear hits), a contour that crosses or touches itself, two contours
// that cross or touch. Nothing else is changed: orientation is decided by
// the forest (reconstruct/forest.hpp).

#include <cstddef>
#include <vector>

#include "reconstruct/contour_set.hpp"
#include "reconstruct/error.hpp"
#include "reconstruct/geometry.hpp"

namespace lamina::reconstruct {

struct ContourOptions {
  double tolerance_mm = 1e-6;  ///< points closer than this are one point
};

/// A cleaned, simple, closed polygon of one level.
struct Contour {
  std::vector<Point2> points;     ///< implicitly closed, >= 3 points, simple
  std::size_t input_index = 0;    ///< index of the RawContour it came from
  std::size_t source_line = 0;    ///< its "contour" line in the file, 0 when unknown
};

/// What cleaning removed from one level (the documented repairs).
struct ContourRepairs {
  std::size_t duplicates = 0;
  std::size_t collinear = 0;
  std::size_t spikes = 0;
  std::size_t total() const noexcept { return duplicates + collinear + spikes; }
};

struct CleanLevel {
  double z = 0;
  std::size_t source_line = 0;
  std::vector<Contour> contours;
  ContourRepairs repairs;
};

/// Cleans and validates every contour of a level (see the file comment).
Result<CleanLevel> clean_level(const RawLevel& level, const ContourOptions& options = {});

/// Cleans one polygon in place (duplicates, collinear points, spikes).
ContourRepairs clean_polygon(std::vector<Point2>& points, double tolerance_mm);

}  // namespace lamina::reconstruct
