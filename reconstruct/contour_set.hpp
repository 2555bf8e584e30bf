#pragma once
// The raw content of a contour file (DESIGN.md section 4.2) or of one scanned
// level: closed polygons per level, before cleaning and validation.

#include <cstddef>
#include <vector>

#include "reconstruct/geometry.hpp"

namespace lamina::reconstruct {

/// One closed polygon as read: implicitly closed, orientation free.
struct RawContour {
  std::vector<Point2> points;
  std::size_t source_line = 0;  ///< line of its "contour" header in the file, 0 when not from a file
};

/// All contours of the plane z = z (or n.p = z for a sweep normal n).
struct RawLevel {
  double z = 0;
  std::vector<RawContour> contours;
  std::size_t source_line = 0;  ///< line of its "level" header, 0 when not from a file
};

/// Levels in file order (any order; z strictly distinct).
struct ContourSet {
  std::vector<RawLevel> levels;
};

}  // namespace lamina::reconstruct
