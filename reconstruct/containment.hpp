#pragma once
// Which loops of a set contain a point: the even-odd test of
// point_in_polygon (polygon_util.hpp) against many loops at once, through
// horizontal strips of all their edges. Built in O(edges); a query costs the
// edges of its strip, so testing one point of each of k contours against n
// loops is O(k + edges) instead of the O(k * edges) of one test per pair.
// Answers are those of point_in_polygon, bit for bit (the same expression
// decides each edge).

#include <cstdint>
#include <vector>

#include "reconstruct/geometry.hpp"

namespace lamina::reconstruct {

class LoopContainment {
 public:
  /// The loops are copied by reference: they must outlive this object.
  explicit LoopContainment(std::vector<const std::vector<Point2>*> loops);

  /// The indices of the loops that contain p, increasing (a point on a
  /// boundary may go either way, as in point_in_polygon).
  std::vector<std::uint32_t> containers(const Point2& p) const;
  /// Whether p lies inside an odd number of the loops (even-odd over all).
  bool inside_odd(const Point2& p) const;

 private:
  template <class F>
  void for_each_crossing(const Point2& p, F&& f) const;

  struct Edge {
    Point2 a, b;
    std::uint32_t loop;
  };
  std::vector<Edge> edges_;
  std::vector<std::uint32_t> first_, strip_edges_;
  double y0_ = 0, y1_ = -1, per_strip_ = 0;
  std::size_t strips_ = 0;
};

}  // namespace lamina::reconstruct
