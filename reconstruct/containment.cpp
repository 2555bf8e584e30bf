#include "reconstruct/containment.hpp"

#include <algorithm>
#include <cmath>

namespace lamina::reconstruct {

LoopContainment::LoopContainment(std::vector<const std::vector<Point2>*> loops) {
  for (std::uint32_t l = 0; l < loops.size(); ++l) {
    const auto& loop = *loops[l];
    const std::size_t n = loop.size();
    // The order of point_in_polygon: edge (i, j) with j the point before i.
    for (std::size_t i = 0, j = n - 1; i < n; j = i++) {
      if (loop[i].y == loop[j].y) continue;  // never crossed by y = c
      edges_.push_back({loop[i], loop[j], l});
    }
  }
  if (edges_.empty()) return;
  y0_ = edges_[0].a.y, y1_ = y0_;
  for (const Edge& e : edges_) y0_ = std::min({y0_, e.a.y, e.b.y}), y1_ = std::max({y1_, e.a.y, e.b.y});
  strips_ = edges_.size();
  per_strip_ = static_cast<double>(strips_) / (y1_ - y0_);
  const auto strip_of = [&](double y) {
    const double s = std::floor((y - y0_) * per_strip_);
    return static_cast<std::size_t>(std::clamp(s, 0.0, static_cast<double>(strips_ - 1)));
  };
  first_.assign(strips_ + 1, 0);
  for (int pass = 0; pass < 2; ++pass) {
    std::vector<std::uint32_t> fill;
    if (pass == 1) {
      for (std::size_t k = 0; k < strips_; ++k) first_[k + 1] += first_[k];
      strip_edges_.resize(first_[strips_]);
      fill.assign(first_.begin(), first_.end() - 1);
    }
    for (std::uint32_t e = 0; e < edges_.size(); ++e) {
      const double ya = edges_[e].a.y, yb = edges_[e].b.y;
      for (std::size_t k = strip_of(std::min(ya, yb)), last = strip_of(std::max(ya, yb)); k <= last; ++k) {
        if (pass == 0) ++first_[k + 1];
        else strip_edges_[fill[k]++] = e;
      }
    }
  }
}

template <class F>
void LoopContainment::for_each_crossing(const Point2& p, F&& f) const {
  if (edges_.empty() || !(p.y >= y0_ && p.y <= y1_)) return;
  const double s = std::floor((p.y - y0_) * per_strip_);
  const std::size_t strip = static_cast<std::size_t>(std::clamp(s, 0.0, static_cast<double>(strips_ - 1)));
  for (std::uint32_t k = first_[strip]; k < first_[strip + 1]; ++k) {
    const Edge& e = edges_[strip_edges_[k]];
    if ((e.a.y > p.y) != (e.b.y > p.y) && p.x < (e.b.x - e.a.x) * (p.y - e.a.y) / (e.b.y - e.a.y) + e.a.x) f(e.loop);
  }
}

std::vector<std::uint32_t> LoopContainment::containers(const Point2& p) const {
  std::vector<std::uint32_t> crossed;
  for_each_crossing(p, [&](std::uint32_t loop) { crossed.push_back(loop); });
  std::sort(crossed.begin(), crossed.end());
  std::vector<std::uint32_t> out;
  for (std::size_t i = 0, j = 0; i < crossed.size(); i = j) {
    while (j < crossed.size() && crossed[j] == crossed[i]) ++j;
    if ((j - i) % 2 == 1) out.push_back(crossed[i]);
  }
  return out;
}

bool LoopContainment::inside_odd(const Point2& p) const {
  bool in = false;
  for_each_crossing(p, [&](std::uint32_t) { in = !in; });
  return in;
}

}  // namespace lamina::reconstruct
