#pragma once
// A uniform grid over segments: the near pairs of a set (or of two sets) in
// expected linear time, and the exact relation of two segments. Used for
// self-intersection and crossing checks, thin walls, the correspondence and
// the shelves.

#include <cstdint>
#include <utility>
#include <vector>

#include "reconstruct/geometry.hpp"

namespace lamina::reconstruct {

struct Segment {
  Point2 a, b;
  std::uint32_t contour = 0;  ///< owner contour
  std::uint32_t edge = 0;     ///< edge index in the owner: from point edge to edge+1
};

/// Pairs (i, j), i < j, of segments whose boxes, grown by `margin_mm`,
/// overlap. Each pair appears once.
std::vector<std::pair<std::uint32_t, std::uint32_t>> near_pairs(const std::vector<Segment>& segments,
                                                                double margin_mm);

/// Pairs (i in first, j in second) whose grown boxes overlap. Each once.
std::vector<std::pair<std::uint32_t, std::uint32_t>> near_pairs(const std::vector<Segment>& first,
                                                                const std::vector<Segment>& second,
                                                                double margin_mm);

/// An axis-aligned box in plan, mm.
struct PlanBox {
  double x0 = 0, y0 = 0, x1 = 0, y1 = 0;
};

/// Pairs (i in first, j in second) of boxes that overlap (closed). Each once;
/// expected O(n + pairs) for boxes of similar sizes.
std::vector<std::pair<std::uint32_t, std::uint32_t>> overlapping_boxes(const std::vector<PlanBox>& first,
                                                                       const std::vector<PlanBox>& second);
/// Pairs (i < j) of boxes of one set that overlap.
std::vector<std::pair<std::uint32_t, std::uint32_t>> overlapping_boxes(const std::vector<PlanBox>& boxes);

enum class SegmentRelation {
  kDisjoint,
  kCross,      ///< interiors cross at one point
  kTouch,      ///< an endpoint lies on the other segment (or endpoints coincide)
  kOverlap,    ///< collinear with a common part of positive length
};

/// Exact relation (CGAL's exact predicates inside).
SegmentRelation relate(const Point2& a0, const Point2& a1, const Point2& b0, const Point2& b1);

/// Exact sign of the orientation of (p, q, r): +1 left turn, -1 right, 0 collinear.
int orientation(const Point2& p, const Point2& q, const Point2& r);

/// Intersection of the supporting lines of two crossing segments (rounded).
Point2 crossing_point(const Point2& a0, const Point2& a1, const Point2& b0, const Point2& b1);

/// Distance between two segments, mm.
double segment_distance(const Point2& a0, const Point2& a1, const Point2& b0, const Point2& b1);

/// Segments of the closed polygon `points`, owned by `contour`.
void append_segments(const std::vector<Point2>& points, std::uint32_t contour, std::vector<Segment>& out);

}  // namespace lamina::reconstruct
