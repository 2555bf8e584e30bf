#pragma once
// The synthetic development set of issue 20: features tilted away from the
// sweep normal, whose sections on neighbouring levels may not overlap.
// Rods, tori and branching rods of radius 1 to 3 level spacings, tilted 30
// to 75 degrees at several azimuths; and, because those always overlap in
// the middle (a rod of radius r at tilt t has sections 2r / cos t long,
// h tan t apart), the features that do not: thin rods (radius 0.3 and 0.6
// spacings) and horns (a body with a tapered spike), whose tips are the
// small sections that a thin tilted feature leaves beside the next level's.
// Each is an implicit solid of known genus and component count, sliced by
// marching squares fine against its radius (tests/reconstruct/shapes.hpp).

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <memory>
#include <numbers>
#include <string>
#include <vector>

#include "tests/reconstruct/shapes.hpp"

namespace lamina::reconstruct::test {

struct Direction {
  double x, y, z;
};

/// The unit direction tilted `tilt_deg` from +z towards azimuth `azimuth_deg`.
inline Direction tilted(double tilt_deg, double azimuth_deg) {
  const double t = tilt_deg * std::numbers::pi / 180, a = azimuth_deg * std::numbers::pi / 180;
  return {std::sin(t) * std::cos(a), std::sin(t) * std::sin(a), std::cos(t)};
}

/// A unit vector square to d.
inline Direction square_to(const Direction& d) {
  Direction u = std::abs(d.z) < 0.9 ? Direction{-d.y, d.x, 0} : Direction{0, -d.z, d.y};
  const double n = length3(u.x, u.y, u.z);
  return {u.x / n, u.y / n, u.z / n};
}

inline Direction cross(const Direction& a, const Direction& b) {
  return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}

/// d turned by `angle_deg` towards the unit vector u (square to d).
inline Direction turned(const Direction& d, const Direction& u, double angle_deg) {
  const double a = angle_deg * std::numbers::pi / 180;
  return {d.x * std::cos(a) + u.x * std::sin(a), d.y * std::cos(a) + u.y * std::sin(a), d.z * std::cos(a) + u.z * std::sin(a)};
}

/// A rod whose radius runs from `r0` at a to `r1` at b (a tapered capsule):
/// distance to the segment minus the radius there. Not a true distance when
/// the radii differ, but its zero set is the tapered solid.
inline double tapered_rod(double x, double y, double z, const double a[3], const double b[3], double r0, double r1) {
  const double bx = b[0] - a[0], by = b[1] - a[1], bz = b[2] - a[2];
  const double px = x - a[0], py = y - a[1], pz = z - a[2];
  const double t = std::clamp((px * bx + py * by + pz * bz) / (bx * bx + by * by + bz * bz), 0.0, 1.0);
  return length3(px - t * bx, py - t * by, pz - t * bz) - (r0 + t * (r1 - r0));
}

struct TiltedShape {
  Shape shape;
  double spacing;  ///< level spacing it is meant for, mm
  double cell;     ///< marching-squares cell, mm
};

/// The box of a set of points grown by `margin`.
inline void bound(Shape& s, const std::vector<std::array<double, 3>>& points, double margin) {
  s.x0 = s.y0 = s.z0 = 1e300;
  s.x1 = s.y1 = s.z1 = -1e300;
  for (const auto& p : points) {
    s.x0 = std::min(s.x0, p[0] - margin), s.x1 = std::max(s.x1, p[0] + margin);
    s.y0 = std::min(s.y0, p[1] - margin), s.y1 = std::max(s.y1, p[1] + margin);
    s.z0 = std::min(s.z0, p[2] - margin), s.z1 = std::max(s.z1, p[2] + margin);
  }
}

/// "rod_r10_tilt30_az0": radius in tenths of a spacing, angles in degrees.
inline std::string tilted_name(const char* kind, double r, double tilt, double azimuth) {
  char buffer[96];
  std::snprintf(buffer, sizeof buffer, "%s_r%02.0f_tilt%.0f_az%.0f", kind, 10 * r, tilt, azimuth);
  return buffer;
}

/// Level spacing 1 mm throughout; radii in spacings.
inline std::vector<TiltedShape> tilted_shapes() {
  const double h = 1.0;
  std::vector<TiltedShape> out;
  const double tilts[] = {30, 45, 60, 75};
  const double azimuths[] = {0, 37, 110};
  for (double tilt : tilts)
    for (double azimuth : azimuths) {
      const Direction d = tilted(tilt, azimuth);
      const Direction u = square_to(d);
      for (double r : {1.0, 2.0, 3.0}) {
        const double length = 12 * r;
        {  // rod
          auto a = std::make_shared<std::array<double, 3>>(std::array<double, 3>{-0.5 * length * d.x, -0.5 * length * d.y, -0.5 * length * d.z});
          auto b = std::make_shared<std::array<double, 3>>(std::array<double, 3>{0.5 * length * d.x, 0.5 * length * d.y, 0.5 * length * d.z});
          Shape s{tilted_name("rod", r, tilt, azimuth), [a, b, r](double x, double y, double z) { return capsule(x, y, z, a->data(), b->data(), r); },
                  0, 0, 0, 0, 0, 0, 0, 1};
          bound(s, {*a, *b}, r + 1);
          out.push_back({s, h, std::min(0.25 * r, 0.3)});
        }
        {  // torus: its axis along d, big radius 3r
          const Direction v = cross(d, u);
          const double big = 3 * r;
          Shape s{tilted_name("torus", r, tilt, azimuth),
                  [d, u, v, big, r](double x, double y, double z) {
                    const double along = x * d.x + y * d.y + z * d.z;
                    const double pu = x * u.x + y * u.y + z * u.z, pv = x * v.x + y * v.y + z * v.z;
                    return length2(length2(pu, pv) - big, along) - r;
                  },
                  0, 0, 0, 0, 0, 0, 1, 1};
          const double reach = big + r + 1;
          bound(s, {{-reach, -reach, -reach}, {reach, reach, reach}}, 0);
          out.push_back({s, h, std::min(0.25 * r, 0.3)});
        }
        {  // branching rod: a trunk along d, two arms 35 degrees either side
          const Direction left = turned(d, u, 35), right = turned(d, u, -35);
          const double arm = 8 * r;
          auto base = std::make_shared<std::array<double, 3>>(std::array<double, 3>{-0.5 * length * d.x, -0.5 * length * d.y, -0.5 * length * d.z});
          auto fork = std::make_shared<std::array<double, 3>>(std::array<double, 3>{0, 0, 0});
          auto tip_l = std::make_shared<std::array<double, 3>>(std::array<double, 3>{arm * left.x, arm * left.y, arm * left.z});
          auto tip_r = std::make_shared<std::array<double, 3>>(std::array<double, 3>{arm * right.x, arm * right.y, arm * right.z});
          Shape s{tilted_name("branch", r, tilt, azimuth),
                  [base, fork, tip_l, tip_r, r](double x, double y, double z) {
                    return std::min({capsule(x, y, z, base->data(), fork->data(), r), capsule(x, y, z, fork->data(), tip_l->data(), 0.8 * r),
                                     capsule(x, y, z, fork->data(), tip_r->data(), 0.8 * r)});
                  },
                  0, 0, 0, 0, 0, 0, 0, 1};
          bound(s, {*base, *fork, *tip_l, *tip_r}, r + 1);
          out.push_back({s, h, std::min(0.2 * r, 0.3)});
        }
        {  // horn: a ball of radius 4r with a spike of base radius r, 10r long, to a point
          auto root = std::make_shared<std::array<double, 3>>(std::array<double, 3>{0, 0, 0});
          auto tip = std::make_shared<std::array<double, 3>>(std::array<double, 3>{14 * r * d.x, 14 * r * d.y, 14 * r * d.z});
          const double ball = 4 * r;
          Shape s{tilted_name("horn", r, tilt, azimuth),
                  [root, tip, r, ball](double x, double y, double z) {
                    return std::min(sphere(x, y, z, ball), tapered_rod(x, y, z, root->data(), tip->data(), r, 0.05 * r));
                  },
                  0, 0, 0, 0, 0, 0, 0, 1};
          bound(s, {{-ball, -ball, -ball}, {ball, ball, ball}, *tip}, 1);
          out.push_back({s, h, std::min(0.15 * r, 0.2)});
        }
      }
      for (double r : {0.3, 0.6}) {  // thin rods: sections that do not overlap in the middle
        const double length = 16;
        auto a = std::make_shared<std::array<double, 3>>(std::array<double, 3>{-0.5 * length * d.x, -0.5 * length * d.y, -0.5 * length * d.z});
        auto b = std::make_shared<std::array<double, 3>>(std::array<double, 3>{0.5 * length * d.x, 0.5 * length * d.y, 0.5 * length * d.z});
        Shape s{tilted_name("thin_rod", r, tilt, azimuth), [a, b, r](double x, double y, double z) { return capsule(x, y, z, a->data(), b->data(), r); },
                0, 0, 0, 0, 0, 0, 0, 1};
        bound(s, {*a, *b}, r + 1);
        out.push_back({s, h, 0.05});
      }
    }
  return out;
}

}  // namespace lamina::reconstruct::test
