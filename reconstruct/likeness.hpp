#pragma once
// Geometric likeness of 2D regions of adjacent levels (the seed paper's
// measures): area, perimeter, centroid, and the boolean algebra of the
// regions (intersection, differences, intersection over union), computed
// with CGAL's 2D boolean operations on an exact kernel inside likeness.cpp.

#include <vector>

#include "reconstruct/geometry.hpp"

namespace lamina::reconstruct {

/// A connected region of material (or of void): one outer boundary and its
/// holes, material on the left of each (outer CCW, holes CW).
struct Region {
  std::vector<Point2> outer;
  std::vector<std::vector<Point2>> holes;
};

struct RegionMeasures {
  double area = 0;        ///< mm^2, holes removed
  double perimeter = 0;   ///< mm, holes included
  Point2 centroid;        ///< of the area
};

RegionMeasures measure(const Region& region) noexcept;
RegionMeasures measure(const std::vector<Region>& regions) noexcept;

struct Likeness {
  double intersection_area = 0;  ///< |A n B|, mm^2
  double union_area = 0;         ///< |A u B|
  double iou = 0;                ///< |A n B| / |A u B|
  double first_only_area = 0;    ///< |A \ B|
  double second_only_area = 0;   ///< |B \ A|
  double centroid_distance = 0;  ///< mm
};

/// Boolean measures of the union of `first` against the union of `second`
/// (bounding boxes are compared first; disjoint boxes skip the booleans).
Likeness likeness(const std::vector<Region>& first, const std::vector<Region>& second);

/// The same measures after translating `second` so that the centroids
/// coincide: shape likeness independent of a sideways shift.
Likeness aligned_likeness(const std::vector<Region>& first, const std::vector<Region>& second);

}  // namespace lamina::reconstruct
