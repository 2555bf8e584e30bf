#include "reconstruct/segment_index.hpp"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>

namespace lamina::reconstruct {
namespace {

using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;

struct Box {
  double x0, y0, x1, y1;
};

Box grown_box(const Segment& s, double margin) {
  return {std::min(s.a.x, s.b.x) - margin, std::min(s.a.y, s.b.y) - margin,
          std::max(s.a.x, s.b.x) + margin, std::max(s.a.y, s.b.y) + margin};
}

bool overlap(const Box& p, const Box& q) {
  return p.x0 <= q.x1 && q.x0 <= p.x1 && p.y0 <= q.y1 && q.y0 <= p.y1;
}

// Cells in compressed-row form: cell c holds items[start[c] .. start[c+1]).
// An item is (set << 31) | index.
class Grid {
 public:
  Grid(const std::vector<Box>& boxes) : boxes_(boxes) {
    double x0 = INFINITY, y0 = INFINITY, x1 = -INFINITY, y1 = -INFINITY, size = 0;
    for (const Box& b : boxes) {
      x0 = std::min(x0, b.x0), y0 = std::min(y0, b.y0);
      x1 = std::max(x1, b.x1), y1 = std::max(y1, b.y1);
      size += std::max(b.x1 - b.x0, b.y1 - b.y0);
    }
    const double n = static_cast<double>(std::max<std::size_t>(boxes.size(), 1));
    const double width = std::max(x1 - x0, 1e-12), height = std::max(y1 - y0, 1e-12);
    double cell = std::max(size / n, std::sqrt(width * height / n));
    cell = std::max(cell, 1e-12);
    // Bound the cell count to a few per item so memory stays linear.
    while ((width / cell + 1) * (height / cell + 1) > 4 * n + 16) cell *= 1.5;
    origin_x_ = x0, origin_y_ = y0, cell_ = cell;
    nx_ = static_cast<std::size_t>(width / cell) + 1;
    ny_ = static_cast<std::size_t>(height / cell) + 1;
    // Each box's cell range, computed once: filling the cells and the
    // corner rule below read it.
    spans_.resize(boxes.size());
    start_.assign(nx_ * ny_ + 1, 0);
    for (std::size_t i = 0; i < boxes.size(); ++i) {
      const Box& b = boxes[i];
      Span& s = spans_[i];
      s = {static_cast<std::uint32_t>(cell_x(b.x0)), static_cast<std::uint32_t>(cell_x(b.x1)),
           static_cast<std::uint32_t>(cell_y(b.y0)), static_cast<std::uint32_t>(cell_y(b.y1))};
      for (std::size_t cy = s.y0; cy <= s.y1; ++cy)
        for (std::size_t cx = s.x0; cx <= s.x1; ++cx) ++start_[cy * nx_ + cx + 1];
    }
    for (std::size_t c = 0; c < nx_ * ny_; ++c) start_[c + 1] += start_[c];
    items_.resize(start_.back());
    std::vector<std::size_t> fill(start_.begin(), start_.end() - 1);
    for (std::size_t i = 0; i < boxes.size(); ++i) {
      const Span& s = spans_[i];
      for (std::size_t cy = s.y0; cy <= s.y1; ++cy)
        for (std::size_t cx = s.x0; cx <= s.x1; ++cx) items_[fill[cy * nx_ + cx]++] = static_cast<std::uint32_t>(i);
    }
  }

  std::size_t cell_x(double x) const {
    return std::min(nx_ - 1, static_cast<std::size_t>(std::max(0.0, (x - origin_x_) / cell_)));
  }
  std::size_t cell_y(double y) const {
    return std::min(ny_ - 1, static_cast<std::size_t>(std::max(0.0, (y - origin_y_) / cell_)));
  }

  // Calls f(i, j) once for every overlapping pair i < j.
  template <class F>
  void for_pairs(F&& f) const {
    for (std::size_t c = 0; c < nx_ * ny_; ++c) {
      for (std::size_t p = start_[c]; p < start_[c + 1]; ++p) {
        for (std::size_t q = p + 1; q < start_[c + 1]; ++q) {
          const std::uint32_t i = items_[p], j = items_[q];
          const Box& bi = boxes_[i];
          const Box& bj = boxes_[j];
          if (!overlap(bi, bj)) continue;
          // Report the pair only in the cell holding the low corner of the
          // boxes' intersection: once per pair. (The cell of the larger
          // low coordinate is the larger of the two cells: cell_x and
          // cell_y are monotonic.)
          const std::size_t cx = std::max(spans_[i].x0, spans_[j].x0), cy = std::max(spans_[i].y0, spans_[j].y0);
          if (cx + cy * nx_ != c) continue;
          f(std::min(i, j), std::max(i, j));
        }
      }
    }
  }

 private:
  struct Span {
    std::uint32_t x0, x1, y0, y1;  ///< cells covered, inclusive
  };
  const std::vector<Box>& boxes_;
  std::vector<Span> spans_;
  double origin_x_ = 0, origin_y_ = 0, cell_ = 1;
  std::size_t nx_ = 1, ny_ = 1;
  std::vector<std::size_t> start_;
  std::vector<std::uint32_t> items_;
};

}  // namespace

std::vector<std::pair<std::uint32_t, std::uint32_t>> near_pairs(const std::vector<Segment>& segments,
                                                                double margin_mm) {
  std::vector<Box> boxes;
  boxes.reserve(segments.size());
  for (const Segment& s : segments) boxes.push_back(grown_box(s, margin_mm));
  std::vector<std::pair<std::uint32_t, std::uint32_t>> pairs;
  if (segments.size() < 2) return pairs;
  Grid grid(boxes);
  grid.for_pairs([&](std::uint32_t i, std::uint32_t j) { pairs.emplace_back(i, j); });
  return pairs;
}

std::vector<std::pair<std::uint32_t, std::uint32_t>> near_pairs(const std::vector<Segment>& first,
                                                                const std::vector<Segment>& second,
                                                                double margin_mm) {
  std::vector<std::pair<std::uint32_t, std::uint32_t>> pairs;
  if (first.empty() || second.empty()) return pairs;
  std::vector<Box> boxes;
  boxes.reserve(first.size() + second.size());
  for (const Segment& s : first) boxes.push_back(grown_box(s, margin_mm));
  for (const Segment& s : second) boxes.push_back(grown_box(s, margin_mm));
  const auto split = static_cast<std::uint32_t>(first.size());
  Grid grid(boxes);
  grid.for_pairs([&](std::uint32_t i, std::uint32_t j) {
    if (i < split && j >= split) pairs.emplace_back(i, j - split);
  });
  return pairs;
}

std::vector<std::pair<std::uint32_t, std::uint32_t>> overlapping_boxes(const std::vector<PlanBox>& first,
                                                                       const std::vector<PlanBox>& second) {
  std::vector<std::pair<std::uint32_t, std::uint32_t>> pairs;
  if (first.empty() || second.empty()) return pairs;
  std::vector<Box> boxes;
  boxes.reserve(first.size() + second.size());
  for (const PlanBox& b : first) boxes.push_back({b.x0, b.y0, b.x1, b.y1});
  for (const PlanBox& b : second) boxes.push_back({b.x0, b.y0, b.x1, b.y1});
  const auto split = static_cast<std::uint32_t>(first.size());
  Grid grid(boxes);
  grid.for_pairs([&](std::uint32_t i, std::uint32_t j) {
    if (i < split && j >= split) pairs.emplace_back(i, j - split);
  });
  return pairs;
}

std::vector<std::pair<std::uint32_t, std::uint32_t>> overlapping_boxes(const std::vector<PlanBox>& boxes) {
  std::vector<std::pair<std::uint32_t, std::uint32_t>> pairs;
  if (boxes.size() < 2) return pairs;
  std::vector<Box> grid_boxes;
  grid_boxes.reserve(boxes.size());
  for (const PlanBox& b : boxes) grid_boxes.push_back({b.x0, b.y0, b.x1, b.y1});
  Grid grid(grid_boxes);
  grid.for_pairs([&](std::uint32_t i, std::uint32_t j) { pairs.emplace_back(i, j); });
  return pairs;
}

int orientation(const Point2& p, const Point2& q, const Point2& r) {
  // Two equal points are collinear with any third: the common case of
  // adjacent edges sharing a vertex, which no floating-point filter can
  // certify and CGAL would settle with exact arithmetic.
  if ((p.x == q.x && p.y == q.y) || (q.x == r.x && q.y == r.y) || (p.x == r.x && p.y == r.y)) return 0;
  // Shewchuk's first-stage filter for orient2d ("Adaptive precision
  // floating-point arithmetic and fast robust geometric predicates", 1997):
  // the rounded determinant has the exact sign when it exceeds this bound.
  // Tiny magnitudes (where underflow could void the bound) go to CGAL.
  const double left = (p.x - r.x) * (q.y - r.y), right = (p.y - r.y) * (q.x - r.x);
  const double det = left - right, sum = std::abs(left) + std::abs(right);
  constexpr double eps = std::numeric_limits<double>::epsilon() / 2;
  constexpr double bound = (3.0 + 16.0 * eps) * eps;
  if (sum > 1e-280 && std::abs(det) > bound * sum) return det > 0 ? 1 : -1;
  const auto o = CGAL::orientation(Kernel::Point_2(p.x, p.y), Kernel::Point_2(q.x, q.y), Kernel::Point_2(r.x, r.y));
  return o == CGAL::LEFT_TURN ? 1 : o == CGAL::RIGHT_TURN ? -1 : 0;
}

namespace {
// p collinear with segment (a, b): is it within the closed segment?
bool on_segment(const Point2& a, const Point2& b, const Point2& p) {
  return std::min(a.x, b.x) <= p.x && p.x <= std::max(a.x, b.x) && std::min(a.y, b.y) <= p.y &&
         p.y <= std::max(a.y, b.y);
}
}  // namespace

SegmentRelation relate(const Point2& a0, const Point2& a1, const Point2& b0, const Point2& b1) {
  const int o1 = orientation(a0, a1, b0), o2 = orientation(a0, a1, b1);
  const int o3 = orientation(b0, b1, a0), o4 = orientation(b0, b1, a1);
  if (o1 == 0 && o2 == 0) {
    // Collinear: overlap of positive length, a single common point, or none.
    const bool horizontal = std::abs(a1.x - a0.x) + std::abs(b1.x - b0.x) >= std::abs(a1.y - a0.y) + std::abs(b1.y - b0.y);
    auto key = [&](const Point2& p) { return horizontal ? p.x : p.y; };
    const double lo = std::max(std::min(key(a0), key(a1)), std::min(key(b0), key(b1)));
    const double hi = std::min(std::max(key(a0), key(a1)), std::max(key(b0), key(b1)));
    if (lo < hi) return SegmentRelation::kOverlap;
    if (lo == hi) return SegmentRelation::kTouch;
    return SegmentRelation::kDisjoint;
  }
  if (o1 * o2 < 0 && o3 * o4 < 0) return SegmentRelation::kCross;
  if ((o1 == 0 && on_segment(a0, a1, b0)) || (o2 == 0 && on_segment(a0, a1, b1)) ||
      (o3 == 0 && on_segment(b0, b1, a0)) || (o4 == 0 && on_segment(b0, b1, a1)))
    return SegmentRelation::kTouch;
  return SegmentRelation::kDisjoint;
}

Point2 crossing_point(const Point2& a0, const Point2& a1, const Point2& b0, const Point2& b1) {
  const double dx = a1.x - a0.x, dy = a1.y - a0.y, ex = b1.x - b0.x, ey = b1.y - b0.y;
  const double denominator = dx * ey - dy * ex;
  if (denominator == 0) return a0;
  double t = ((b0.x - a0.x) * ey - (b0.y - a0.y) * ex) / denominator;
  t = std::clamp(t, 0.0, 1.0);
  return {a0.x + t * dx, a0.y + t * dy};
}

namespace {
double point_segment_distance(const Point2& p, const Point2& a, const Point2& b) {
  const double dx = b.x - a.x, dy = b.y - a.y;
  const double length2 = dx * dx + dy * dy;
  double t = length2 > 0 ? ((p.x - a.x) * dx + (p.y - a.y) * dy) / length2 : 0.0;
  t = std::clamp(t, 0.0, 1.0);
  return std::hypot(p.x - (a.x + t * dx), p.y - (a.y + t * dy));
}
}  // namespace

double segment_distance(const Point2& a0, const Point2& a1, const Point2& b0, const Point2& b1) {
  if (relate(a0, a1, b0, b1) != SegmentRelation::kDisjoint) return 0.0;
  return std::min({point_segment_distance(a0, b0, b1), point_segment_distance(a1, b0, b1),
                   point_segment_distance(b0, a0, a1), point_segment_distance(b1, a0, a1)});
}

void append_segments(const std::vector<Point2>& points, std::uint32_t contour, std::vector<Segment>& out) {
  const std::size_t n = points.size();
  for (std::size_t i = 0; i < n; ++i)
    out.push_back({points[i], points[(i + 1) % n], contour, static_cast<std::uint32_t>(i)});
}

}  // namespace lamina::reconstruct
