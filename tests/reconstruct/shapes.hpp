#pragma once
// Analytic solids of known topology for the reconstruction tests, and their
// exact planar sections: f(x, y, z) < 0 inside (signed distances or
// unions/differences of them). Sections are traced by marching squares with
// every contour point moved onto the surface by bisection, so each point of
// every level lies on the true surface (to 1e-10 mm).

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include "reconstruct/contour_set.hpp"
#include "reconstruct/mesh.hpp"

namespace lamina::reconstruct::test {

using Field = std::function<double(double, double, double)>;

struct Shape {
  std::string name;
  Field f;
  double x0, y0, z0, x1, y1, z1;  ///< bounding box, mm
  long genus;
  std::size_t components;
};

inline double length2(double x, double y) { return std::sqrt(x * x + y * y); }
inline double length3(double x, double y, double z) { return std::sqrt(x * x + y * y + z * z); }

inline double sphere(double x, double y, double z, double r) { return length3(x, y, z) - r; }
/// Torus around the z axis.
inline double torus_z(double x, double y, double z, double big, double small) {
  return length2(length2(x, y) - big, z) - small;
}
/// Torus around the y axis (lying).
inline double torus_y(double x, double y, double z, double big, double small) {
  return length2(length2(x, z) - big, y) - small;
}
/// Capsule from a to b, radius r.
inline double capsule(double x, double y, double z, const double a[3], const double b[3], double r) {
  const double bx = b[0] - a[0], by = b[1] - a[1], bz = b[2] - a[2];
  const double px = x - a[0], py = y - a[1], pz = z - a[2];
  const double t = std::clamp((px * bx + py * by + pz * bz) / (bx * bx + by * by + bz * bz), 0.0, 1.0);
  return length3(px - t * bx, py - t * by, pz - t * bz) - r;
}
/// Vertical cylinder of radius r around (cx, cy), z in [za, zb].
inline double cylinder(double x, double y, double z, double cx, double cy, double r, double za, double zb) {
  const double dr = length2(x - cx, y - cy) - r;
  const double dz = std::max(za - z, z - zb);
  return std::min(std::max(dr, dz), 0.0) + length2(std::max(dr, 0.0), std::max(dz, 0.0));
}
inline double box(double x, double y, double z, const double lo[3], const double hi[3]) {
  const double dx = std::max(lo[0] - x, x - hi[0]), dy = std::max(lo[1] - y, y - hi[1]), dz = std::max(lo[2] - z, z - hi[2]);
  return std::min(std::max({dx, dy, dz}), 0.0) + length3(std::max(dx, 0.0), std::max(dy, 0.0), std::max(dz, 0.0));
}

/// The shapes of the issue, each with its genus and component count.
inline std::vector<Shape> analytic_shapes() {
  std::vector<Shape> s;
  s.push_back({"sphere", [](double x, double y, double z) { return sphere(x, y, z, 20); }, -21, -21, -21, 21, 21, 21, 0, 1});
  s.push_back({"torus_standing", [](double x, double y, double z) { return torus_z(x, y, z, 15, 6); }, -22, -22, -7, 22, 22, 7, 1, 1});
  s.push_back({"torus_lying", [](double x, double y, double z) { return torus_y(x, y, z, 15, 6); }, -22, -7, -22, 22, 7, 22, 1, 1});
  s.push_back({"double_torus",
               [](double x, double y, double z) { return std::min(torus_z(x - 11, y, z, 10, 4), torus_z(x + 11, y, z, 10, 4)); },
               -26, -15, -5, 26, 15, 5, 2, 1});
  static const double hip[3] = {0, 0, 20}, neck[3] = {0, 0, 38}, left[3] = {-13, 0, 2}, right[3] = {13, 0, 2};
  auto pants = [](double x, double y, double z) {
    return std::min({capsule(x, y, z, hip, neck, 8), capsule(x, y, z, hip, left, 5), capsule(x, y, z, hip, right, 5)});
  };
  s.push_back({"pants", pants, -20, -10, -4, 20, 10, 47, 0, 1});
  s.push_back({"pants_inverted", [pants](double x, double y, double z) { return pants(x, y, -z); }, -20, -10, -47, 20, 10, 4, 0, 1});
  s.push_back({"cup",
               [](double x, double y, double z) {
                 return std::max(cylinder(x, y, z, 0, 0, 15, 0, 30), -cylinder(x, y, z, 0, 0, 10, 8, 40));
               },
               -16, -16, -1, 16, 16, 31, 0, 1});
  s.push_back({"two_bodies",
               [](double x, double y, double z) { return std::min(sphere(x - 16, y, z, 10), sphere(x + 16, y, z - 4, 11)); },
               -28, -12, -12, 27, 12, 16, 0, 2});
  static const double slot_lo[3] = {0, -3, -5}, slot_hi[3] = {20, 3, 15};
  s.push_back({"c_into_ring",
               [](double x, double y, double z) {
                 const double ring = std::max(cylinder(x, y, z, 0, 0, 15, 0, 30), -cylinder(x, y, z, 0, 0, 8, -5, 35));
                 return std::max(ring, -box(x, y, z, slot_lo, slot_hi));
               },
               -16, -16, -1, 16, 16, 31, 1, 1});
  s.push_back({"island_in_hole",
               [](double x, double y, double z) {
                 const double cup = std::max(cylinder(x, y, z, 0, 0, 16, 0, 30), -cylinder(x, y, z, 0, 0, 11, 6, 40));
                 return std::min(cup, cylinder(x, y, z, 0, 0, 4, 2, 20));
               },
               -17, -17, -1, 17, 17, 31, 0, 1});
  return s;
}

/// The planar section of `f` at height z: closed contours, points on the
/// surface. Marching squares over cells of `cell` mm.
inline RawLevel section(const Field& f, double z, double x0, double y0, double x1, double y1, double cell) {
  const int nx = static_cast<int>(std::ceil((x1 - x0) / cell)) + 1, ny = static_cast<int>(std::ceil((y1 - y0) / cell)) + 1;
  auto X = [&](int i) { return x0 + i * cell; };
  auto Y = [&](int j) { return y0 + j * cell; };
  std::vector<double> v(static_cast<std::size_t>(nx * ny));
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i) {
      double value = f(X(i), Y(j), z);
      if (value == 0) value = 1e-12;  // no node exactly on the surface
      v[static_cast<std::size_t>(j * nx + i)] = value;
    }
  auto val = [&](int i, int j) { return v[static_cast<std::size_t>(j * nx + i)]; };
  // Crossing point on a grid edge: id = 2 * node + direction (0: +x, 1: +y).
  std::map<long, Point2> crossing;
  auto edge_point = [&](int i, int j, int dir) -> long {
    const long id = 2L * (j * nx + i) + dir;
    if (crossing.count(id)) return id;
    double ax = X(i), ay = Y(j), bx = dir == 0 ? X(i + 1) : ax, by = dir == 1 ? Y(j + 1) : ay;
    double fa = f(ax, ay, z);
    for (int k = 0; k < 80; ++k) {
      const double mx = 0.5 * (ax + bx), my = 0.5 * (ay + by), fm = f(mx, my, z);
      if ((fm < 0) == (fa < 0)) ax = mx, ay = my, fa = fm; else bx = mx, by = my;
    }
    crossing[id] = {0.5 * (ax + bx), 0.5 * (ay + by)};
    return id;
  };
  std::map<long, std::vector<long>> links;
  auto link = [&](long a, long b) { links[a].push_back(b), links[b].push_back(a); };
  for (int j = 0; j + 1 < ny; ++j)
    for (int i = 0; i + 1 < nx; ++i) {
      // Corners 0 (i,j) 1 (i+1,j) 2 (i+1,j+1) 3 (i,j+1); edges 0 bottom, 1 right, 2 top, 3 left.
      const bool in0 = val(i, j) < 0, in1 = val(i + 1, j) < 0, in2 = val(i + 1, j + 1) < 0, in3 = val(i, j + 1) < 0;
      std::vector<int> edges;
      auto e = [&](int k) -> long {
        switch (k) {
          case 0: return edge_point(i, j, 0);
          case 1: return edge_point(i + 1, j, 1);
          case 2: return edge_point(i, j + 1, 0);
          default: return edge_point(i, j, 1);
        }
      };
      const bool c[4] = {in0, in1, in2, in3};
      for (int k = 0; k < 4; ++k) if (c[k] != c[(k + 1) % 4]) edges.push_back(k);
      if (edges.size() == 2) link(e(edges[0]), e(edges[1]));
      else if (edges.size() == 4) {
        const bool centre = f(X(i) + 0.5 * cell, Y(j) + 0.5 * cell, z) < 0;
        // Join the edges around the corners that differ from the centre.
        if (c[0] != centre) link(e(3), e(0)), link(e(1), e(2));
        else link(e(0), e(1)), link(e(2), e(3));
      }
    }
  RawLevel level;
  level.z = z;
  std::map<long, bool> seen;
  for (const auto& [start, next] : links) {
    if (seen[start]) continue;
    RawContour contour;
    long previous = -1, current = start;
    while (!seen[current]) {
      seen[current] = true;
      contour.points.push_back(crossing[current]);
      const auto& n = links[current];
      const long go = n[0] != previous ? n[0] : n[1];
      previous = current;
      current = go;
    }
    level.contours.push_back(std::move(contour));
  }
  return level;
}

/// Levels at z0 + offset + k * spacing inside (z0, z1).
inline ContourSet slice(const Shape& shape, double spacing, double offset_fraction = 0.37, double cell = 0.7) {
  ContourSet set;
  for (double z = shape.z0 + offset_fraction * spacing; z < shape.z1; z += spacing) {
    RawLevel level = section(shape.f, z, shape.x0, shape.y0, shape.x1, shape.y1, cell);
    set.levels.push_back(std::move(level));
  }
  return set;
}

/// An upper bound of the distance from p to the surface f = 0: a surface
/// point is found along the gradient and bisected. Infinity if none is
/// found within `reach` mm.
inline double distance_along(const Field& f, const Point3& p, double v, double gx, double gy, double gz, double reach);

inline double distance_to_surface(const Field& f, const Point3& p, double reach) {
  const double h = 1e-4;
  const double v = f(p.x, p.y, p.z);
  if (v == 0) return 0;
  double gx = (f(p.x + h, p.y, p.z) - f(p.x - h, p.y, p.z)) / (2 * h);
  double gy = (f(p.x, p.y + h, p.z) - f(p.x, p.y - h, p.z)) / (2 * h);
  double gz = (f(p.x, p.y, p.z + h) - f(p.x, p.y, p.z - h)) / (2 * h);
  const double g = length3(gx, gy, gz);
  const double s = v > 0 ? -1 : 1;  // walk toward the surface
  double best = std::numeric_limits<double>::infinity();
  if (g > 0) best = distance_along(f, p, v, gx * s / g, gy * s / g, gz * s / g, reach);
  // For a signed distance |f| is the distance; for unions and differences
  // it is a lower bound, so accept the gradient's answer when it is close.
  if (best <= 1.5 * std::abs(v) + 1e-9) return best;
  // On a crease or an axis the gradient misleads: try the 26 directions of
  // a cube's neighbours (each hit is a real surface point: an upper bound).
  for (int i = -1; i <= 1; ++i)
    for (int j = -1; j <= 1; ++j)
      for (int k = -1; k <= 1; ++k) {
        if (i == 0 && j == 0 && k == 0) continue;
        const double n = length3(i, j, k);
        best = std::min(best, distance_along(f, p, v, i / n, j / n, k / n, reach));
      }
  return best;
}

/// Distance to the first sign change of f along the unit direction g.
inline double distance_along(const Field& f, const Point3& p, double v, double gx, double gy, double gz, double reach) {
  const int steps = 64;
  double previous = 0;
  for (int k = 1; k <= steps; ++k) {
    const double t = reach * k / steps;
    if ((f(p.x + t * gx, p.y + t * gy, p.z + t * gz) > 0) != (v > 0)) {
      double lo = previous, hi = t;
      for (int b = 0; b < 50; ++b) {
        const double m = 0.5 * (lo + hi);
        if ((f(p.x + m * gx, p.y + m * gy, p.z + m * gz) > 0) != (v > 0)) hi = m; else lo = m;
      }
      return hi;
    }
    previous = t;
  }
  return std::numeric_limits<double>::infinity();
}

}  // namespace lamina::reconstruct::test
