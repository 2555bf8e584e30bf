#pragma once
// Small builders of levels for the reconstruction unit tests.

#include <cmath>
#include <numbers>
#include <vector>

#include "reconstruct/contour_set.hpp"
#include "reconstruct/level.hpp"

namespace lamina::reconstruct::test {

inline std::vector<Point2> circle(double cx, double cy, double r, int n, double phase = 0) {
  std::vector<Point2> p;
  for (int i = 0; i < n; ++i) {
    const double a = phase + 2 * std::numbers::pi * i / n;
    p.push_back({cx + r * std::cos(a), cy + r * std::sin(a)});
  }
  return p;
}

inline std::vector<Point2> rectangle(double x0, double y0, double x1, double y1) {
  return {{x0, y0}, {x1, y0}, {x1, y1}, {x0, y1}};
}

/// A C opening to +x around (0, 0): outer half-size s, slot half-height g, wall w.
inline std::vector<Point2> c_shape(double s, double g, double w) {
  return {{-s, -s}, {s, -s}, {s, -g}, {-s + w, -g}, {-s + w, g}, {s, g}, {s, s}, {-s, s}};
}

inline RawLevel raw_level(double z, const std::vector<std::vector<Point2>>& contours) {
  RawLevel level;
  level.z = z;
  for (const auto& c : contours) level.contours.push_back({c, 0});
  return level;
}

inline Level make_level(double z, const std::vector<std::vector<Point2>>& contours) {
  Result<Level> r = prepare_level(raw_level(z, contours));
  return std::move(r).value();
}

}  // namespace lamina::reconstruct::test
