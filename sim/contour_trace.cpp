#include "sim/contour_trace.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <optional>
#include <string>

#include "sim/part.hpp"

namespace lamina::sim {

namespace {

Vec3 add(Vec3 a, Vec3 b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
Vec3 sub(Vec3 a, Vec3 b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
Vec3 mul(double s, Vec3 a) { return {s * a.x, s * a.y, s * a.z}; }
double dot(Vec3 a, Vec3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
Vec3 cross(Vec3 a, Vec3 b) { return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x}; }
double norm(Vec3 a) { return std::sqrt(dot(a, a)); }
Vec3 unit(Vec3 a) {
  const double n = norm(a);
  return n > 0 ? mul(1.0 / n, a) : Vec3{0, 0, 0};
}

constexpr double k_degree = std::numbers::pi / 180;
constexpr double k_sample_step = 6 * k_degree;   ///< coarse angular step of the search circle
constexpr double k_last_angle = -168 * k_degree; ///< how far round the circle it looks (from +90)
constexpr double k_min_step_mm = 1e-3;

}  // namespace

ContourTrace trace_contour(const Part& part, const ContourTraceRequest& q) {
  ContourTrace out;
  const auto& tree = part.probe_tree();
  const Vec3 n_plane = unit(q.plane_normal);
  const double r = q.radius_mm;
  // Free: the ball there neither touches nor cuts the part (0.1 um of slack,
  // so a ball resting on the surface counts as free).
  auto free = [&](Vec3 p) { return !tree.overlaps(p, r - 1e-7); };
  auto surface_normal = [&](Vec3 c, Vec3 fallback) {
    const Vec3 towards = sub(c, part.closest_point(c));
    return norm(towards) > 1e-12 ? unit(towards) : fallback;
  };
  // The in-plane outward normal: the surface normal projected on the plane.
  auto outward = [&](Vec3 normal, Vec3 fallback) {
    const Vec3 in_plane = sub(normal, mul(dot(normal, n_plane), n_plane));
    return norm(in_plane) > 1e-6 ? unit(in_plane) : fallback;
  };

  if (norm(n_plane) == 0) {
    out.failure = "the plane normal has no norm";
    return out;
  }
  Vec3 c = q.start;
  Vec3 normal = surface_normal(c, {0, 0, 1});
  Vec3 m = outward(normal, unit(cross(n_plane, sub(q.direction_point, c))));
  if (norm(m) == 0) {
    out.failure = "the start's surface normal lies along the plane normal";
    return out;
  }
  // Travel direction: along the contour, toward the direction point.
  const double side = dot(cross(n_plane, m), sub(q.direction_point, c)) >= 0 ? 1.0 : -1.0;
  out.points.push_back({c, normal});
  out.path.push_back({c, normal});

  const double stop_radius = 0.5 * q.stop_diameter_mm;
  bool armed = norm(sub(c, q.stop_centre)) >= stop_radius;  // a start inside the sphere first leaves it
  int entries = 0;
  bool in_entry = false;
  double best = 0;
  std::size_t best_index = 0;

  double last_phi = 0;  ///< where the last sample lay on its search circle (0: straight ahead)
  // The search circle's radius: under 2 r, so a point of it inside the
  // material is always within r of the surface (the overlap test sees it).
  const double step = std::min(std::max(q.step_mm, k_min_step_mm), 1.8 * r);
  double since_reported = 0;  ///< path length since the last reported point
  const std::size_t max_samples = static_cast<std::size_t>(q.max_length_mm / step) * 4 + 16;
  while (out.path.size() < max_samples) {
    const Vec3 t = mul(side, cross(n_plane, m));
    double h = step;
    std::optional<Vec3> next;
    while (!next) {
      auto at = [&](double phi) { return add(c, mul(h, add(mul(std::cos(phi), t), mul(std::sin(phi), m)))); };
      // Start a little outward of where the contour turned last time, and
      // go further out while that is blocked (a concave corner ahead).
      double phi_free = std::min(90 * k_degree, last_phi + 3 * k_sample_step);
      while (!free(at(phi_free)) && phi_free < 90 * k_degree) phi_free = std::min(90 * k_degree, phi_free + 3 * k_sample_step);
      if (!free(at(phi_free))) {  // even straight out is blocked: a slot narrower than the step
        h *= 0.5;
        if (h < k_min_step_mm) {
          out.failure = "the ball is wedged at " + std::to_string(c.x) + ", " + std::to_string(c.y) + ", " +
                        std::to_string(c.z);
          return out;
        }
        continue;
      }
      // Round from there, forward and on into the material, to the first contact.
      double phi_blocked = 0;
      bool found = false;
      for (double phi = phi_free - k_sample_step; phi >= k_last_angle - 1e-12; phi -= k_sample_step) {
        if (!free(at(phi))) {
          phi_blocked = phi;
          found = true;
          break;
        }
        phi_free = phi;
      }
      if (!found) {
        out.failure = "contact lost: nothing to follow within the step (a feature thinner than the step?)";
        return out;
      }
      // The locus between them: distance to the part minus the radius
      // changes sign; regula falsi (Illinois) on it, keeping the free end.
      auto gap = [&](double phi) { return tree.distance(at(phi)) - r; };
      double g_free = gap(phi_free);                   // true gap at the free end, >= 0
      double f_free = g_free, f_blocked = gap(phi_blocked);  // the weighted ends
      int side_kept = 0;
      for (int i = 0; i < 60 && g_free > 1e-9 && std::abs(phi_free - phi_blocked) > 1e-12; ++i) {
        double phi = f_free - f_blocked != 0 ? phi_free - f_free * (phi_free - phi_blocked) / (f_free - f_blocked)
                                             : 0.5 * (phi_free + phi_blocked);
        if (!(std::min(phi_free, phi_blocked) < phi && phi < std::max(phi_free, phi_blocked)))
          phi = 0.5 * (phi_free + phi_blocked);
        const double f = gap(phi);
        if (f >= 0) {
          phi_free = phi;
          f_free = g_free = f;
          if (side_kept == 1) f_blocked *= 0.5;
          side_kept = 1;
        } else {
          phi_blocked = phi;
          f_blocked = f;
          if (side_kept == -1) f_free *= 0.5;
          side_kept = -1;
        }
      }
      last_phi = phi_free;
      Vec3 p = at(phi_free);
      p = sub(p, mul(dot(sub(p, q.start), n_plane), n_plane));  // stay in the plane despite rounding
      next = p;
    }
    if (!q.envelope.contains(*next)) {
      out.left_envelope = true;
      out.failure = "the contour leaves the machine volume";
      return out;
    }
    const double moved = norm(sub(*next, c));
    out.length_mm += moved;
    since_reported += moved;
    c = *next;
    normal = surface_normal(c, m);
    m = outward(normal, m);
    out.path.push_back({c, normal});
    const double d = norm(sub(c, q.stop_centre));
    const bool inside = d < stop_radius;
    // A point every step_mm of path, and every one the stop test looks at.
    if (since_reported + 1e-9 >= q.step_mm || (armed && (inside || in_entry))) {
      since_reported = 0;
      out.points.push_back({c, normal});
    }
    if (!armed) {
      armed = !inside;
    } else if (inside && !in_entry) {
      in_entry = true;
      ++entries;
      best = d;
      best_index = out.points.size() - 1;
    } else if (in_entry) {
      if (inside && d < best) {
        best = d;
        best_index = out.points.size() - 1;
      } else if (entries == q.stop_entry) {
        // Past the nearest point of the n-th entry: the scan ends there.
        const Vec3 end = out.points[best_index].centre;
        out.points.resize(best_index + 1);
        while (!out.path.empty() && !(out.path.back().centre == end)) out.path.pop_back();
        out.stopped = true;
        out.length_mm = 0;
        for (std::size_t i = 1; i < out.path.size(); ++i)
          out.length_mm += norm(sub(out.path[i].centre, out.path[i - 1].centre));
        return out;
      }
      if (!inside) in_entry = false;
    }
    if (out.length_mm > q.max_length_mm) break;
  }
  out.failure = "the stop sphere was not reached within " + std::to_string(static_cast<long>(q.max_length_mm)) + " mm";
  return out;
}

double trace_time_s(const std::vector<TracedPoint>& points, double speed_mm_per_s, double acceleration_mm_per_s2) {
  const std::size_t n = points.size();
  if (n < 2 || !(speed_mm_per_s > 0)) return 0;
  const double a = acceleration_mm_per_s2 > 0 ? acceleration_mm_per_s2 : 1e12;
  std::vector<double> s(n, 0), v(n, speed_mm_per_s);
  for (std::size_t i = 1; i < n; ++i) s[i] = norm(sub(points[i].centre, points[i - 1].centre));
  // Where the path bends, v^2 / radius of curvature stays within a.
  for (std::size_t i = 1; i + 1 < n; ++i) {
    const Vec3 u = unit(sub(points[i].centre, points[i - 1].centre));
    const Vec3 w = unit(sub(points[i + 1].centre, points[i].centre));
    const double turn = std::acos(std::clamp(dot(u, w), -1.0, 1.0));
    if (turn < 1e-9) continue;
    const double chord = 0.5 * (s[i] + s[i + 1]);
    const double radius = chord / (2 * std::sin(0.5 * turn));
    v[i] = std::min(v[i], std::sqrt(a * radius));
  }
  v[0] = v[n - 1] = 0;  // from rest, to rest
  for (std::size_t i = 1; i < n; ++i) v[i] = std::min(v[i], std::sqrt(v[i - 1] * v[i - 1] + 2 * a * s[i]));
  for (std::size_t i = n - 1; i-- > 0;) v[i] = std::min(v[i], std::sqrt(v[i + 1] * v[i + 1] + 2 * a * s[i + 1]));
  // Each segment from v[i-1] to v[i]: up to the highest speed it allows,
  // cruise, down (exact for a trapezoidal profile within the segment).
  double t = 0;
  for (std::size_t i = 1; i < n; ++i) {
    const double v0 = v[i - 1], v1 = v[i];
    const double peak = std::min(speed_mm_per_s, std::sqrt(std::max(0.0, (2 * a * s[i] + v0 * v0 + v1 * v1) / 2)));
    const double up = (peak * peak - v0 * v0) / (2 * a), down = (peak * peak - v1 * v1) / (2 * a);
    t += (peak - v0) / a + (peak - v1) / a + (peak > 0 ? std::max(0.0, s[i] - up - down) / peak : 0);
  }
  return t;
}

}  // namespace lamina::sim
