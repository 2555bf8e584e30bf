#include "daemon/search_map.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "daemon/plane_geometry.hpp"

namespace lamina::daemon {

using namespace plane;

namespace {

double bin_angle(std::size_t k) { return 2 * std::numbers::pi * static_cast<double>(k) / Fence::k_bins; }

}  // namespace

std::vector<Point2> Fence::polygon() const {
  // Walked at the travel feed, each vertex a stop: legs of about 20 mm at
  // least (every second or fourth bin on a small fence), never fewer than
  // eight. A vertex then stands for the bins up to its neighbours: their
  // largest radius, pushed out so the chords clear it.
  const double bin_leg = 2 * std::numbers::pi * max_radius() / k_bins;
  const std::size_t stride = bin_leg * 4 <= 20 ? 4 : bin_leg * 2 <= 20 ? 2 : 1;
  const double push = stride > 1 ? 1 / std::cos(std::numbers::pi * static_cast<double>(stride) / k_bins) : 1;
  std::vector<Point2> p;
  p.reserve(k_bins / stride);
  for (std::size_t k = 0; k < k_bins; k += stride) {
    double r = radius[k];
    for (std::size_t j = 1; j < stride; ++j)
      r = std::max({r, radius[(k + j) % k_bins], radius[(k + k_bins - j) % k_bins]});
    p.push_back(centre + (stride > 1 ? r * push : r) * Point2{std::cos(bin_angle(k)), std::sin(bin_angle(k))});
  }
  return p;
}

bool Fence::contains(Point2 p) const { return plane::inside(p, polygon()); }

double Fence::max_radius() const { return *std::max_element(radius.begin(), radius.end()); }

void Fence::enclose(Point2 p, double margin) {
  const double d = distance(p, centre);
  const double bin = 2 * std::numbers::pi / k_bins;
  // A chord between two neighbouring radii R dips R (1 - cos(bin / 2))
  // inside them: a radius of (d + margin) / cos(bin) keeps the point clear
  // of the chords of every bin within reach.
  const double needed = (d + margin) / std::cos(bin);
  if (d <= margin) {
    for (auto& r : radius) r = std::max(r, needed);
    return;
  }
  const double half = std::asin(std::min(1.0, margin / d)) + bin;
  const double angle = std::atan2(p.y - centre.y, p.x - centre.x);
  for (std::size_t k = 0; k < k_bins; ++k) {
    double delta = std::remainder(bin_angle(k) - angle, 2 * std::numbers::pi);
    if (std::abs(delta) <= half) radius[k] = std::max(radius[k], needed);
  }
}

double SectionProfile::perimeter() const {
  // Ramanujan's approximation for the ellipse of semi-axes a, b.
  const double a = 0.5 * width_u, b = 0.5 * width_v;
  if (a + b <= 0) return 0;
  const double h = (a - b) * (a - b) / ((a + b) * (a + b));
  return std::numbers::pi * (a + b) * (1 + 3 * h / (10 + std::sqrt(4 - 3 * h)));
}

double SectionProfile::area() const { return std::numbers::pi * 0.25 * width_u * width_v; }

std::optional<SearchMap::SizeEstimate> SearchMap::size_at(double level) const {
  std::optional<SizeEstimate> total;
  for (const auto& fence : profiles) {
    if (fence.empty()) continue;
    SectionProfile p = fence.front();
    if (level >= fence.back().level) {
      p = fence.back();
    } else if (level > fence.front().level) {
      const auto hi = std::lower_bound(fence.begin(), fence.end(), level,
                                       [](const SectionProfile& s, double z) { return s.level < z; });
      const auto lo = std::prev(hi);
      const double t = (level - lo->level) / std::max(hi->level - lo->level, 1e-9);
      p.width_u = lo->width_u + t * (hi->width_u - lo->width_u);
      p.width_v = lo->width_v + t * (hi->width_v - lo->width_v);
    }
    if (!total) total = SizeEstimate{};
    total->perimeter += p.perimeter();
    total->area += p.area();
  }
  return total;
}

double SearchMap::fenced_area() const {
  double area = 0;
  for (const auto& fence : fences)
    if (fence.certified) area += 0.5 * std::abs(twice_area(fence.polygon()));
  return area;
}

bool SearchMap::fenced(Point2 p) const {
  if (!surveyed) return false;
  for (const auto& fence : fences)
    if (fence.certified && fence.contains(p)) return true;
  return false;
}

std::pair<long, long> SearchMap::cell_of(Point2 p) const {
  return {static_cast<long>(std::floor(p.x / cell_)), static_cast<long>(std::floor(p.y / cell_))};
}

Point2 SearchMap::centre_of(std::pair<long, long> cell) const {
  return {(static_cast<double>(cell.first) + 0.5) * cell_, (static_cast<double>(cell.second) + 0.5) * cell_};
}

const FreeColumn* SearchMap::column(std::pair<long, long> cell) const {
  auto it = columns_.find(cell);
  return it == columns_.end() ? nullptr : &it->second;
}

void SearchMap::record(std::pair<long, long> cell, double level, bool stopped, bool from_clearance) {
  auto [it, inserted] = columns_.try_emplace(cell, FreeColumn{level, stopped, from_clearance});
  if (inserted) return;
  auto& c = it->second;
  if (from_clearance && (!c.from_clearance || level < c.free_to)) {
    c = {level, stopped, true};  // free from the top, and as deep as any
  } else if (!from_clearance && !c.from_clearance && level < c.free_to) {
    c = {level, stopped, false};
  } else if (stopped && !c.stopped && level > c.free_to) {
    c.stopped = true;  // free this far, and then the part: covered below here
    c.free_to = level;
  }
}

bool SearchMap::free_at(std::pair<long, long> cell, double level) const {
  const auto* c = column(cell);
  return c && c->from_clearance && c->free_to <= level + 1e-9;
}

}  // namespace lamina::daemon
