#include "sim/probe_physics.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace lamina::sim {

namespace {

constexpr std::uint32_t k_leaf_size = 4;

inline Vec3 operator+(Vec3 a, Vec3 b) noexcept { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
inline Vec3 operator-(Vec3 a, Vec3 b) noexcept { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
inline Vec3 operator*(double s, Vec3 a) noexcept { return {s * a.x, s * a.y, s * a.z}; }
inline double dot(Vec3 a, Vec3 b) noexcept { return a.x * b.x + a.y * b.y + a.z * b.z; }
inline Vec3 cross(Vec3 a, Vec3 b) noexcept {
  return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}
inline double coord(Vec3 v, int axis) noexcept { return axis == 0 ? v.x : axis == 1 ? v.y : v.z; }

/// Smallest t in [0, t_best) where f(t) = A t^2 + B t + C (a squared distance
/// minus r^2, so A >= 0) becomes <= 0 while decreasing. C <= 0 means the ball
/// already touches the feature at t = 0: a contact only if it goes deeper.
inline bool entering_root(double a, double b, double c, double t_best, double& t) noexcept {
  if (c <= 0) {
    if (b < 0 && t_best > 0) {
      t = 0;
      return true;
    }
    return false;
  }
  if (b >= 0 || a <= 0) return false;
  const double disc = b * b - 4 * a * c;
  if (disc < 0) return false;
  const double q = -0.5 * (b - std::sqrt(disc));  // > 0 since b < 0
  const double root = c / q;                        // the smaller root
  if (root >= t_best) return false;
  t = root;
  return true;
}

}  // namespace

Vec3 closest_point_on_triangle(Vec3 p, Vec3 a, Vec3 b, Vec3 c) noexcept {
  const Vec3 ab = b - a, ac = c - a, ap = p - a;
  const double d1 = dot(ab, ap), d2 = dot(ac, ap);
  if (d1 <= 0 && d2 <= 0) return a;
  const Vec3 bp = p - b;
  const double d3 = dot(ab, bp), d4 = dot(ac, bp);
  if (d3 >= 0 && d4 <= d3) return b;
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) return a + (d1 / (d1 - d3)) * ab;
  const Vec3 cp = p - c;
  const double d5 = dot(ab, cp), d6 = dot(ac, cp);
  if (d6 >= 0 && d5 <= d6) return c;
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) return a + (d2 / (d2 - d6)) * ac;
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) return b + ((d4 - d3) / ((d4 - d3) + (d5 - d6))) * (c - b);
  const double denom = va + vb + vc;
  if (denom == 0) return a;  // degenerate (all three points equal)
  const double v = vb / denom, w = vc / denom;
  return a + v * ab + w * ac;
}

ProbeTree::ProbeTree(const TriangleMesh& mesh) {
  triangles_.reserve(mesh.triangles.size());
  std::vector<Vec3> centroids;
  centroids.reserve(mesh.triangles.size());
  for (const auto& t : mesh.triangles) {
    Triangle tri{mesh.vertices.at(t[0]), mesh.vertices.at(t[1]), mesh.vertices.at(t[2]), {}};
    const Vec3 n = cross(tri.b - tri.a, tri.c - tri.a);
    const double length = std::sqrt(dot(n, n));
    if (length > 0) tri.normal = (1.0 / length) * n;
    triangles_.push_back(tri);
    centroids.push_back((1.0 / 3.0) * (tri.a + tri.b + tri.c));
  }
  order_.resize(triangles_.size());
  for (std::uint32_t i = 0; i < order_.size(); ++i) order_[i] = i;
  if (triangles_.empty()) return;
  nodes_.reserve(2 * triangles_.size() / k_leaf_size + 2);
  nodes_.emplace_back();
  // Iterative build: (node, begin, end) work items.
  struct Item {
    std::uint32_t node, begin, end;
  };
  std::vector<Item> work{{0, 0, static_cast<std::uint32_t>(order_.size())}};
  while (!work.empty()) {
    const Item item = work.back();
    work.pop_back();
    Node node;
    double clo[3], chi[3];
    for (int k = 0; k < 3; ++k) {
      node.lo[k] = clo[k] = std::numeric_limits<double>::infinity();
      node.hi[k] = chi[k] = -std::numeric_limits<double>::infinity();
    }
    for (std::uint32_t i = item.begin; i < item.end; ++i) {
      const Triangle& tri = triangles_[order_[i]];
      for (const Vec3& v : {tri.a, tri.b, tri.c})
        for (int k = 0; k < 3; ++k) {
          node.lo[k] = std::min(node.lo[k], coord(v, k));
          node.hi[k] = std::max(node.hi[k], coord(v, k));
        }
      for (int k = 0; k < 3; ++k) {
        clo[k] = std::min(clo[k], coord(centroids[order_[i]], k));
        chi[k] = std::max(chi[k], coord(centroids[order_[i]], k));
      }
    }
    if (item.end - item.begin <= k_leaf_size) {
      node.first = item.begin;
      node.count = item.end - item.begin;
      nodes_[item.node] = node;
      continue;
    }
    int axis = 0;
    for (int k = 1; k < 3; ++k)
      if (chi[k] - clo[k] > chi[axis] - clo[axis]) axis = k;
    const std::uint32_t middle = item.begin + (item.end - item.begin) / 2;
    std::nth_element(order_.begin() + item.begin, order_.begin() + middle, order_.begin() + item.end,
                     [&](std::uint32_t l, std::uint32_t r) { return coord(centroids[l], axis) < coord(centroids[r], axis); });
    node.first = static_cast<std::uint32_t>(nodes_.size());
    node.count = 0;
    nodes_[item.node] = node;
    nodes_.emplace_back();
    nodes_.emplace_back();
    work.push_back({node.first, item.begin, middle});
    work.push_back({node.first + 1, middle, item.end});
  }
}

std::optional<SweepContact> ProbeTree::first_contact(Vec3 from, Vec3 to, double radius) const {
  if (nodes_.empty()) return std::nullopt;
  const Vec3 d = to - from;
  const double dd = dot(d, d);
  if (dd == 0) return std::nullopt;
  const double r2 = radius * radius;
  const double p[3] = {from.x, from.y, from.z};
  const double dir[3] = {d.x, d.y, d.z};
  double inv[3];
  for (int k = 0; k < 3; ++k) inv[k] = dir[k] != 0 ? 1.0 / dir[k] : 0.0;

  // Entry parameter of the segment into a node's box grown by the radius
  // (conservative: the grown box contains the Minkowski sum box + ball).
  auto enter = [&](const Node& node, double t_best, double& t_in) {
    double t0 = 0, t1 = t_best;
    for (int k = 0; k < 3; ++k) {
      const double lo = node.lo[k] - radius, hi = node.hi[k] + radius;
      if (dir[k] == 0) {
        if (p[k] < lo || p[k] > hi) return false;
        continue;
      }
      double ta = (lo - p[k]) * inv[k], tb = (hi - p[k]) * inv[k];
      if (ta > tb) std::swap(ta, tb);
      t0 = std::max(t0, ta);
      t1 = std::min(t1, tb);
      if (t0 > t1) return false;
    }
    t_in = t0;
    return true;
  };

  double t_best = 1.0 + 1e-15;  // contacts exactly at the end of the segment count
  std::optional<std::uint32_t> best_triangle;
  double best_t = 0;

  auto sweep_triangle = [&](std::uint32_t index) {
    const Triangle& tri = triangles_[index];
    double t = 0;
    // Face: the ball meets the triangle's plane with its contact point inside.
    if (tri.normal.x != 0 || tri.normal.y != 0 || tri.normal.z != 0) {
      const double h0 = dot(from - tri.a, tri.normal);
      const double hd = dot(d, tri.normal);
      const Vec3& n = tri.normal;
      // The centre stays farther than r from the plane, on one side, over
      // the rest of the sweep: no part of this triangle can be touched.
      const double h_end = h0 + hd * std::min(t_best, 1.0);
      if ((h0 > radius && h_end > radius) || (h0 < -radius && h_end < -radius)) return;
      auto inside = [&](Vec3 q) {
        return dot(cross(tri.b - tri.a, q - tri.a), n) >= 0 && dot(cross(tri.c - tri.b, q - tri.b), n) >= 0 &&
               dot(cross(tri.a - tri.c, q - tri.c), n) >= 0;
      };
      if (std::abs(h0) > radius) {
        if (h0 * hd < 0) {
          const double s = h0 > 0 ? 1.0 : -1.0;
          t = (s * radius - h0) / hd;
          if (t < t_best) {
            const Vec3 q = from + t * d - (s * radius) * n;
            if (inside(q)) {
              t_best = best_t = t;
              best_triangle = index;
              return;  // nothing of this triangle is touched earlier
            }
          }
        }
      } else if ((h0 * hd < 0 || (h0 == 0 && hd != 0)) && inside(from - h0 * n)) {
        t_best = best_t = 0;
        best_triangle = index;
        return;
      }
    }
    // Edges: the ball centre meets the cylinder of radius r around each edge.
    const Vec3 verts[3] = {tri.a, tri.b, tri.c};
    for (int k = 0; k < 3; ++k) {
      const Vec3 a = verts[k], e = verts[(k + 1) % 3] - a;
      const double ee = dot(e, e);
      if (ee == 0) continue;
      const Vec3 m = from - a;
      const Vec3 m_perp = m - (dot(m, e) / ee) * e;
      const Vec3 d_perp = d - (dot(d, e) / ee) * e;
      if (entering_root(dot(d_perp, d_perp), 2 * dot(m_perp, d_perp), dot(m_perp, m_perp) - r2, t_best, t)) {
        const double u = dot(from + t * d - a, e) / ee;
        if (u >= 0 && u <= 1) {
          t_best = best_t = t;
          best_triangle = index;
        }
      }
    }
    // Vertices: the ball centre meets the sphere of radius r around each vertex.
    for (const Vec3& v : verts) {
      const Vec3 m = from - v;
      if (entering_root(dd, 2 * dot(m, d), dot(m, m) - r2, t_best, t)) {
        t_best = best_t = t;
        best_triangle = index;
      }
    }
  };

  // Nearest-first traversal with a small explicit stack.
  struct Entry {
    std::uint32_t node;
    double t_in;
  };
  Entry stack[128];
  int top = 0;
  double t_root = 0;
  if (!enter(nodes_[0], t_best, t_root)) return std::nullopt;
  stack[top++] = {0, t_root};
  while (top > 0) {
    const Entry entry = stack[--top];
    if (entry.t_in > t_best) continue;
    const Node& node = nodes_[entry.node];
    if (node.count > 0) {
      for (std::uint32_t i = node.first; i < node.first + node.count; ++i) sweep_triangle(order_[i]);
      continue;
    }
    double ta = 0, tb = 0;
    const bool hit_a = enter(nodes_[node.first], t_best, ta);
    const bool hit_b = enter(nodes_[node.first + 1], t_best, tb);
    if (hit_a && hit_b) {
      if (ta <= tb) {
        stack[top++] = {node.first + 1, tb};
        stack[top++] = {node.first, ta};
      } else {
        stack[top++] = {node.first, ta};
        stack[top++] = {node.first + 1, tb};
      }
    } else if (hit_a) {
      stack[top++] = {node.first, ta};
    } else if (hit_b) {
      stack[top++] = {node.first + 1, tb};
    }
  }
  if (!best_triangle) return std::nullopt;
  SweepContact contact;
  contact.t = std::min(best_t, 1.0);
  contact.centre = from + contact.t * d;
  const Triangle& tri = triangles_[*best_triangle];
  contact.surface_point = closest_point_on_triangle(contact.centre, tri.a, tri.b, tri.c);
  contact.triangle = *best_triangle;
  return contact;
}

namespace {
inline double box_distance2(const double lo[3], const double hi[3], Vec3 p) noexcept {
  double sum = 0;
  const double q[3] = {p.x, p.y, p.z};
  for (int k = 0; k < 3; ++k) {
    const double excess = q[k] < lo[k] ? lo[k] - q[k] : q[k] > hi[k] ? q[k] - hi[k] : 0.0;
    sum += excess * excess;
  }
  return sum;
}
}  // namespace

bool ProbeTree::overlaps(Vec3 p, double radius) const {
  if (nodes_.empty() || radius <= 0) return false;
  const double r2 = radius * radius;
  std::uint32_t stack[128];
  int top = 0;
  stack[top++] = 0;
  while (top > 0) {
    const Node& node = nodes_[stack[--top]];
    if (box_distance2(node.lo, node.hi, p) >= r2) continue;
    if (node.count > 0) {
      for (std::uint32_t i = node.first; i < node.first + node.count; ++i) {
        const Triangle& tri = triangles_[order_[i]];
        const Vec3 q = closest_point_on_triangle(p, tri.a, tri.b, tri.c) - p;
        if (dot(q, q) < r2) return true;
      }
      continue;
    }
    stack[top++] = node.first;
    stack[top++] = node.first + 1;
  }
  return false;
}

double ProbeTree::distance(Vec3 p) const {
  double best2 = std::numeric_limits<double>::infinity();
  if (nodes_.empty()) return best2;
  struct Entry {
    std::uint32_t node;
    double d2;
  };
  Entry stack[128];
  int top = 0;
  stack[top++] = {0, box_distance2(nodes_[0].lo, nodes_[0].hi, p)};
  while (top > 0) {
    const Entry entry = stack[--top];
    if (entry.d2 >= best2) continue;
    const Node& node = nodes_[entry.node];
    if (node.count > 0) {
      for (std::uint32_t i = node.first; i < node.first + node.count; ++i) {
        const Triangle& tri = triangles_[order_[i]];
        const Vec3 q = closest_point_on_triangle(p, tri.a, tri.b, tri.c) - p;
        best2 = std::min(best2, dot(q, q));
      }
      continue;
    }
    const double da = box_distance2(nodes_[node.first].lo, nodes_[node.first].hi, p);
    const double db = box_distance2(nodes_[node.first + 1].lo, nodes_[node.first + 1].hi, p);
    if (da <= db) {
      stack[top++] = {node.first + 1, db};
      stack[top++] = {node.first, da};
    } else {
      stack[top++] = {node.first, da};
      stack[top++] = {node.first + 1, db};
    }
  }
  return std::sqrt(best2);
}

}  // namespace lamina::sim
