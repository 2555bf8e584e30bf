#include "reconstruct/mesh_check.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <initializer_list>
#include <limits>
#include <memory>
#include <numeric>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Polygon_mesh_processing/distance.h>
#include <CGAL/box_intersection_d.h>
#include <CGAL/intersections.h>

#include "reconstruct/surface_mesh.hpp"

namespace lamina::reconstruct {
namespace {

using detail::Kernel;
using detail::SurfaceMesh;
using detail::to_surface_mesh;
using CgalPoint = Kernel::Point_3;
using Triangle = std::array<std::uint32_t, 3>;

CgalPoint to_cgal(const Point3& p) { return {p.x, p.y, p.z}; }

// 32-bit entries, written once by iota (not zeroed first): a mesh's union
// finds are a few MB, and their memory traffic was most of a check.
class UnionFind {
 public:
  explicit UnionFind(std::size_t n) : parent_(new std::uint32_t[n]) {
    std::iota(parent_.get(), parent_.get() + n, std::uint32_t{0});
  }
  std::uint32_t find(std::uint32_t i) {
    while (parent_[i] != i) {
      parent_[i] = parent_[parent_[i]];  // path halving
      i = parent_[i];
    }
    return i;
  }
  void unite(std::uint32_t a, std::uint32_t b) {
    a = find(a);
    b = find(b);
    if (a != b) parent_[std::max(a, b)] = std::min(a, b);
  }

 private:
  std::unique_ptr<std::uint32_t[]> parent_;
};

bool has_repeated_index(const Triangle& t) { return t[0] == t[1] || t[1] == t[2] || t[0] == t[2]; }

/// One side of a triangle, keyed by its sorted vertex pair.
struct EdgeUse {
  std::uint64_t key;       ///< (min << 32) | max
  std::uint32_t triangle;  ///< index into mesh.triangles
  std::uint8_t corner;     ///< local index of the edge's first vertex (directed a->b = corner, corner+1)
  bool forward;            ///< true when the triangle walks the edge min -> max
};

constexpr int k_unknown = 2;

// The sign of a rounded determinant `det` whose error is at most `bound`
// times `magnitude` (the sum of its terms' absolute values), else k_unknown;
// tiny magnitudes, where underflow could void the bound, are unknown too.
inline int certain_sign(double det, double magnitude, double bound) {
  if (!(magnitude > 1e-250)) return k_unknown;
  if (det > bound * magnitude) return 1;
  if (-det > bound * magnitude) return -1;
  return k_unknown;
}

// The sign of the orientation of (a, b, c, d) when floating point settles
// it, else k_unknown (the caller decides exactly). Four points in one
// coordinate plane (a level: same z) are coplanar, exactly 0. Otherwise the
// rounded determinant counts when it exceeds the first-stage bound of
// Shewchuk's orient3d ("Adaptive precision floating-point arithmetic and
// fast robust geometric predicates", 1997), which covers the rounding of
// the differences and products; tiny magnitudes (where underflow could void
// the bound) are left unknown.
int certain_orientation(const Point3& a, const Point3& b, const Point3& c, const Point3& d) {
  if ((a.z == d.z && b.z == d.z && c.z == d.z) || (a.x == d.x && b.x == d.x && c.x == d.x) ||
      (a.y == d.y && b.y == d.y && c.y == d.y))
    return 0;
  const double adx = a.x - d.x, bdx = b.x - d.x, cdx = c.x - d.x;
  const double ady = a.y - d.y, bdy = b.y - d.y, cdy = c.y - d.y;
  const double adz = a.z - d.z, bdz = b.z - d.z, cdz = c.z - d.z;
  const double bdxcdy = bdx * cdy, cdxbdy = cdx * bdy;
  const double cdxady = cdx * ady, adxcdy = adx * cdy;
  const double adxbdy = adx * bdy, bdxady = bdx * ady;
  const double det = adz * (bdxcdy - cdxbdy) + bdz * (cdxady - adxcdy) + cdz * (adxbdy - bdxady);
  const double permanent = (std::abs(bdxcdy) + std::abs(cdxbdy)) * std::abs(adz) +
                           (std::abs(cdxady) + std::abs(adxcdy)) * std::abs(bdz) +
                           (std::abs(adxbdy) + std::abs(bdxady)) * std::abs(cdz);
  constexpr double eps = std::numeric_limits<double>::epsilon() / 2;
  return certain_sign(det, permanent, (7.0 + 56.0 * eps) * eps);
}

// The same for three points of a plane (Shewchuk's orient2d, first stage).
int certain_orientation(double px, double py, double qx, double qy, double rx, double ry) {
  const double left = (px - rx) * (qy - ry), right = (py - ry) * (qx - rx);
  const double det = left - right, sum = std::abs(left) + std::abs(right);
  constexpr double eps = std::numeric_limits<double>::epsilon() / 2;
  return certain_sign(det, sum, (3.0 + 16.0 * eps) * eps);
}

// Whether r and s lie strictly on opposite sides of the line pq in some
// projection onto a coordinate plane in which p, q, r are not collinear.
// Then, should the four points be coplanar, that projection maps their
// plane one-to-one and r and s are on opposite sides of pq in it too.
bool certainly_opposite(const Point3& p, const Point3& q, const Point3& r, const Point3& s) {
  const auto opposite = [](double px, double py, double qx, double qy, double rx, double ry, double sx, double sy) {
    const int o_r = certain_orientation(px, py, qx, qy, rx, ry), o_s = certain_orientation(px, py, qx, qy, sx, sy);
    return o_r != k_unknown && o_s != k_unknown && o_r * o_s < 0;
  };
  return opposite(p.x, p.y, q.x, q.y, r.x, r.y, s.x, s.y) || opposite(p.x, p.z, q.x, q.z, r.x, r.z, s.x, s.z) ||
         opposite(p.y, p.z, q.y, q.z, r.y, r.z, s.y, s.z);
}

// Does segment pq meet the closed (non-degenerate) triangle abc? 1 or 0
// when floating point settles it, else k_unknown. The line pq misses
// the triangle when it passes two of the triangle's sides on opposite
// hands (two of orientation(p, q, side) strictly opposite: then the line is
// not in the triangle's plane and meets it outside); the segment misses it
// when both ends are strictly on one side of its plane; it meets it when
// the ends are strictly on both sides and the line passes every side on
// the same hand (or on one).
int certain_segment_meets(const Point3& a, const Point3& b, const Point3& c, const Point3& p, const Point3& q) {
  // Disjoint boxes first (exact, and the common case in a fan).
  const auto apart = [](double a0, double a1, double a2, double p0, double p1) {
    return std::max(p0, p1) < std::min({a0, a1, a2}) || std::min(p0, p1) > std::max({a0, a1, a2});
  };
  if (apart(a.x, b.x, c.x, p.x, q.x) || apart(a.y, b.y, c.y, p.y, q.y) || apart(a.z, b.z, c.z, p.z, q.z)) return 0;
  const int sp = certain_orientation(a, b, c, p), sq = certain_orientation(a, b, c, q);
  if (sp != k_unknown && sp != 0 && sp == sq) return 0;
  const int o[3] = {certain_orientation(p, q, a, b), certain_orientation(p, q, b, c), certain_orientation(p, q, c, a)};
  bool positive = false, negative = false, unknown = false;
  for (int s : o) positive |= s == 1, negative |= s == -1, unknown |= s == k_unknown;
  if (positive && negative) return 0;
  if (!unknown && sp != k_unknown && sq != k_unknown && sp * sq < 0) return 1;
  return k_unknown;
}

// Whether the points are all strictly on one side of the plane of the
// (non-degenerate) triangle, shown in floating point; false when unsure.
bool certainly_off_plane(const Point3& t0, const Point3& t1, const Point3& t2, std::initializer_list<const Point3*> points) {
  int side = 0;
  for (const Point3* p : points) {
    const int s = certain_orientation(t0, t1, t2, *p);
    if (s == 0 || s == k_unknown || (side != 0 && s != side)) return false;
    side = s;
  }
  return true;
}

/// Do two non-degenerate triangles of the soup intersect other than along
/// what they share? Same rules as CGAL's PMP::self_intersections, applied to
/// vertex indices so that non-manifold soups can be checked too (PMP needs a
/// valid halfedge graph). Floating-point filters settle the common cases
/// (see certain_orientation); CGAL's exact predicates decide the rest.
bool faces_intersect(const TriangleMesh& mesh, const Triangle& a, const Triangle& b) {
  int shared = 0;
  int ia = -1, ib = -1;  // a shared corner in each
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      if (a[i] == b[j]) {
        ++shared;
        ia = i;
        ib = j;
      }
  const auto& v = mesh.vertices;
  const auto p = [&](std::uint32_t i) { return to_cgal(v[i]); };
  if (shared == 3) return true;  // the same triangle twice
  if (shared == 2) {
    // The two opposite vertices: the triangles overlap when they are coplanar
    // and on the same side of the shared edge.
    std::uint32_t oa = 0, ob = 0, e0 = 0, e1 = 0;
    for (int i = 0; i < 3; ++i) {
      if (a[i] != b[0] && a[i] != b[1] && a[i] != b[2]) oa = a[i];
      if (b[i] != a[0] && b[i] != a[1] && b[i] != a[2]) ob = b[i];
    }
    bool first = true;
    for (int i = 0; i < 3; ++i)
      if (a[i] != oa) (first ? e0 : e1) = a[i], first = false;
    const int o = certain_orientation(v[e0], v[e1], v[oa], v[ob]);
    if (o == 1 || o == -1) return false;  // not coplanar
    if (certainly_opposite(v[e0], v[e1], v[oa], v[ob])) return false;
    return CGAL::coplanar(p(e0), p(e1), p(oa), p(ob)) &&
           CGAL::coplanar_orientation(p(e0), p(e1), p(oa), p(ob)) == CGAL::POSITIVE;
  }
  const Point3 &a0 = v[a[0]], &a1 = v[a[1]], &a2 = v[a[2]];
  const Point3 &b0 = v[b[0]], &b1 = v[b[1]], &b2 = v[b[2]];
  if (shared == 1) {
    // They meet at the shared vertex; anything more shows as the opposite
    // side of one crossing the other triangle.
    const std::uint32_t sa0 = a[(ia + 1) % 3], sa1 = a[(ia + 2) % 3];
    const std::uint32_t sb0 = b[(ib + 1) % 3], sb1 = b[(ib + 2) % 3];
    const int sb_meets = certain_segment_meets(a0, a1, a2, v[sb0], v[sb1]);
    if (sb_meets == 1) return true;
    const int sa_meets = certain_segment_meets(b0, b1, b2, v[sa0], v[sa1]);
    if (sa_meets == 1) return true;
    if (sb_meets == 0 && sa_meets == 0) return false;
    if (sb_meets == k_unknown) {
      const Kernel::Triangle_3 ta(p(a[0]), p(a[1]), p(a[2]));
      if (CGAL::do_intersect(ta, Kernel::Segment_3(p(sb0), p(sb1)))) return true;
    }
    if (sa_meets == 0) return false;
    const Kernel::Triangle_3 tb(p(b[0]), p(b[1]), p(b[2]));
    return CGAL::do_intersect(tb, Kernel::Segment_3(p(sa0), p(sa1)));
  }
  if (certainly_off_plane(a0, a1, a2, {&b0, &b1, &b2}) || certainly_off_plane(b0, b1, b2, {&a0, &a1, &a2})) return false;
  const Kernel::Triangle_3 ta(p(a[0]), p(a[1]), p(a[2]));
  const Kernel::Triangle_3 tb(p(b[0]), p(b[1]), p(b[2]));
  return CGAL::do_intersect(ta, tb);
}

// Calls test(a, b) once for each pair of usable triangles whose boxes meet
// (closed) with at least one of them in `among` (nullptr: all of them).
// A uniform grid of cells about the size of a box, each pair reported in
// the cell holding the low corner of the boxes' common part; CGAL's
// segment trees instead when the cells would be crowded (many large boxes).
template <typename Usable, typename Test>
void for_each_box_pair(const TriangleMesh& mesh, Usable&& usable, const std::vector<bool>* among, Test&& test) {
  struct Box {
    double lo[3], hi[3];
    std::uint32_t triangle;
    bool among;
  };
  const auto box_of = [&](std::uint32_t t) {
    const auto& tri = mesh.triangles[t];
    const Point3 &p = mesh.vertices[tri[0]], &q = mesh.vertices[tri[1]], &r = mesh.vertices[tri[2]];
    return Box{{std::min({p.x, q.x, r.x}), std::min({p.y, q.y, r.y}), std::min({p.z, q.z, r.z})},
               {std::max({p.x, q.x, r.x}), std::max({p.y, q.y, r.y}), std::max({p.z, q.z, r.z})},
               t,
               among == nullptr || (*among)[t]};
  };
  thread_local std::vector<Box> boxes;
  boxes.clear();
  // The boxes of `among` first; then the others that meet their extent
  // (the rest can meet none of them).
  double extent_lo[3] = {INFINITY, INFINITY, INFINITY}, extent_hi[3] = {-INFINITY, -INFINITY, -INFINITY};
  double size = 0;
  const auto add = [&](const Box& box) {
    double largest = 0;
    for (int k = 0; k < 3; ++k) {
      extent_lo[k] = std::min(extent_lo[k], box.lo[k]);
      extent_hi[k] = std::max(extent_hi[k], box.hi[k]);
      largest = std::max(largest, box.hi[k] - box.lo[k]);
    }
    size += largest;
    boxes.push_back(box);
  };
  for (std::uint32_t t = 0; t < mesh.triangles.size(); ++t)
    if ((among == nullptr || (*among)[t]) && usable(t)) add(box_of(t));
  const std::size_t in_among = boxes.size();
  if (in_among == 0) return;
  if (among != nullptr) {
    const double lo[3] = {extent_lo[0], extent_lo[1], extent_lo[2]}, hi[3] = {extent_hi[0], extent_hi[1], extent_hi[2]};
    for (std::uint32_t t = 0; t < mesh.triangles.size(); ++t) {
      if ((*among)[t]) continue;
      const Box box = box_of(t);
      if (box.lo[0] <= hi[0] && lo[0] <= box.hi[0] && box.lo[1] <= hi[1] && lo[1] <= box.hi[1] && box.lo[2] <= hi[2] &&
          lo[2] <= box.hi[2] && usable(t))
        add(box);
    }
  }
  if (boxes.size() < 2) return;

  // Cells: the mean box size, or larger so that there are at most a few
  // per box.
  const double n = static_cast<double>(boxes.size());
  double extent[3];
  for (int k = 0; k < 3; ++k) extent[k] = std::max(extent_hi[k] - extent_lo[k], 0.0);
  double cell = std::max(size / n, 1e-9 * std::max({extent[0], extent[1], extent[2], 1e-300}));
  const auto cells_along = [&](int k, double c) { return static_cast<std::size_t>(extent[k] / c) + 1; };
  while (static_cast<double>(cells_along(0, cell)) * static_cast<double>(cells_along(1, cell)) *
             static_cast<double>(cells_along(2, cell)) > 4 * n + 64)
    cell *= 1.5;
  const std::size_t nx = cells_along(0, cell), ny = cells_along(1, cell), nz = cells_along(2, cell);
  const double per_cell = 1 / cell;
  const auto index = [&](int k, double x, std::size_t count) {
    return std::min(count - 1, static_cast<std::size_t>(std::max(0.0, (x - extent_lo[k]) * per_cell)));
  };
  // Each box's cells, computed once.
  struct Span {
    std::uint32_t lo[3], hi[3];
  };
  thread_local std::vector<Span> spans;
  thread_local std::vector<std::uint32_t> start, items, fill;
  spans.resize(boxes.size());
  start.assign(nx * ny * nz + 1, 0);
  for (std::size_t i = 0; i < boxes.size(); ++i) {
    Span& s = spans[i];
    for (int k = 0; k < 3; ++k) {
      const std::size_t count = k == 0 ? nx : k == 1 ? ny : nz;
      s.lo[k] = static_cast<std::uint32_t>(index(k, boxes[i].lo[k], count));
      s.hi[k] = static_cast<std::uint32_t>(index(k, boxes[i].hi[k], count));
    }
    for (std::size_t z = s.lo[2]; z <= s.hi[2]; ++z)
      for (std::size_t y = s.lo[1]; y <= s.hi[1]; ++y)
        for (std::size_t x = s.lo[0]; x <= s.hi[0]; ++x) ++start[(z * ny + y) * nx + x + 1];
  }
  // The pairs the cells hold, counted before they are looked at.
  double crowd = 0;
  for (std::size_t c = 0; c + 1 < start.size(); ++c) {
    crowd += 0.5 * static_cast<double>(start[c + 1]) * static_cast<double>(start[c + 1]);
    start[c + 1] += start[c];
  }
  if (crowd <= 64 * n + 4096) {
    items.resize(start.back());
    fill.assign(start.begin(), start.end() - 1);
    for (std::uint32_t i = 0; i < boxes.size(); ++i) {
      const Span& s = spans[i];
      for (std::size_t z = s.lo[2]; z <= s.hi[2]; ++z)
        for (std::size_t y = s.lo[1]; y <= s.hi[1]; ++y)
          for (std::size_t x = s.lo[0]; x <= s.hi[0]; ++x) items[fill[(z * ny + y) * nx + x]++] = i;
    }
    for (std::size_t c = 0; c + 1 < start.size(); ++c)
      for (std::uint32_t p = start[c]; p < start[c + 1]; ++p) {
        const Box& bi = boxes[items[p]];
        const Span& si = spans[items[p]];
        for (std::uint32_t q = p + 1; q < start[c + 1]; ++q) {
          const Box& bj = boxes[items[q]];
          if (!bi.among && !bj.among) continue;
          if (!(bi.lo[0] <= bj.hi[0] && bj.lo[0] <= bi.hi[0] && bi.lo[1] <= bj.hi[1] && bj.lo[1] <= bi.hi[1] &&
                bi.lo[2] <= bj.hi[2] && bj.lo[2] <= bi.hi[2]))
            continue;
          // The cell of the common part's low corner: the larger of the two
          // boxes' low cells (index is monotonic).
          const Span& sj = spans[items[q]];
          const std::size_t corner = (std::max(si.lo[2], sj.lo[2]) * ny + std::max(si.lo[1], sj.lo[1])) * nx +
                                     std::max(si.lo[0], sj.lo[0]);
          if (corner == c) test(bi.triangle, bj.triangle);
        }
      }
    return;
  }
  using CgalBox = CGAL::Box_intersection_d::Box_with_info_d<double, 3, std::uint32_t>;
  std::vector<CgalBox> inside, outside;  // in `among`; not in it
  inside.reserve(in_among);
  for (const Box& b : boxes)
    (b.among ? inside : outside).emplace_back(CGAL::Bbox_3(b.lo[0], b.lo[1], b.lo[2], b.hi[0], b.hi[1], b.hi[2]), b.triangle);
  const auto callback = [&](const CgalBox& x, const CgalBox& y) { test(x.info(), y.info()); };
  CGAL::box_self_intersection_d<CGAL::Sequential_tag>(inside.begin(), inside.end(), callback);
  if (!outside.empty())
    CGAL::box_intersection_d<CGAL::Sequential_tag>(inside.begin(), inside.end(), outside.begin(), outside.end(), callback);
}

// Calls found(a, b) for each intersecting pair of usable triangles with at
// least one of them in `among` (nullptr: all of them).
template <typename Usable, typename Found>
void for_each_self_intersection(const TriangleMesh& mesh, Usable&& usable, Found&& found,
                                const std::vector<bool>* among = nullptr) {
  for_each_box_pair(mesh, usable, among, [&](std::uint32_t a, std::uint32_t b) {
    if (faces_intersect(mesh, mesh.triangles[a], mesh.triangles[b])) found(a, b);
  });
}

// Neither a repeated index nor three collinear corners.
bool usable_triangle(const TriangleMesh& mesh, std::uint32_t t) {
  const auto& tri = mesh.triangles[t];
  return !has_repeated_index(tri) &&
         !CGAL::collinear(to_cgal(mesh.vertices[tri[0]]), to_cgal(mesh.vertices[tri[1]]), to_cgal(mesh.vertices[tri[2]]));
}

}  // namespace

namespace {

MeshCheck run_check(const TriangleMesh& mesh, bool self_intersections) {
  MeshCheck check;
  const std::size_t vertex_count = mesh.vertices.size();
  const std::size_t triangle_count = mesh.triangles.size();
  check.vertices = vertex_count;
  check.triangles = triangle_count;
  for (const auto& t : mesh.triangles)
    for (std::uint32_t v : t)
      if (v >= vertex_count) throw std::invalid_argument("check_mesh: a triangle refers to vertex " + std::to_string(v) + " of " + std::to_string(vertex_count));

  // Triangles with a repeated index have no edges of their own: they count as
  // degenerate and take no part in the topology. Zero-area triangles with
  // distinct indices are combinatorially sound and stay in it.
  std::vector<bool> combinatorial(triangle_count), usable(triangle_count);
  for (std::size_t t = 0; t < triangle_count; ++t) {
    const auto& tri = mesh.triangles[t];
    combinatorial[t] = !has_repeated_index(tri);
    usable[t] = combinatorial[t] && !CGAL::collinear(to_cgal(mesh.vertices[tri[0]]), to_cgal(mesh.vertices[tri[1]]),
                                                     to_cgal(mesh.vertices[tri[2]]));
    if (!usable[t]) ++check.degenerate_triangles;
  }

  std::vector<EdgeUse> uses;
  uses.reserve(3 * triangle_count);
  for (std::uint32_t t = 0; t < triangle_count; ++t) {
    if (!combinatorial[t]) continue;
    const auto& tri = mesh.triangles[t];
    for (std::uint8_t c = 0; c < 3; ++c) {
      const std::uint32_t a = tri[c], b = tri[(c + 1) % 3];
      const std::uint64_t key = (std::uint64_t{std::min(a, b)} << 32) | std::max(a, b);
      uses.push_back({key, t, c, a < b});
    }
  }
  std::sort(uses.begin(), uses.end(), [](const EdgeUse& x, const EdgeUse& y) {
    return x.key != y.key ? x.key < y.key : x.triangle < y.triangle;
  });

  UnionFind triangles_joined(triangle_count);  // components by shared edges
  UnionFind corners_joined(3 * triangle_count);  // fans around each vertex
  UnionFind boundary_joined(vertex_count);       // boundary loops
  std::vector<bool> on_boundary(vertex_count, false);
  const auto corner_of = [&](std::uint32_t t, std::uint32_t v) {
    const auto& tri = mesh.triangles[t];
    return 3 * std::size_t{t} + (tri[0] == v ? 0 : tri[1] == v ? 1 : 2);
  };
  check.oriented = true;
  for (std::size_t begin = 0; begin < uses.size();) {
    std::size_t end = begin;
    while (end < uses.size() && uses[end].key == uses[begin].key) ++end;
    const std::size_t count = end - begin;
    const auto lo = static_cast<std::uint32_t>(uses[begin].key >> 32);
    const auto hi = static_cast<std::uint32_t>(uses[begin].key & 0xffffffffu);
    ++check.edges;
    if (count == 1) {
      ++check.boundary_edges;
      boundary_joined.unite(lo, hi);
      on_boundary[lo] = on_boundary[hi] = true;
    } else if (count == 2) {
      if (uses[begin].forward == uses[begin + 1].forward) check.oriented = false;
    } else {
      ++check.non_manifold_edges;
      check.oriented = false;
    }
    for (std::size_t k = begin + 1; k < end; ++k) {
      triangles_joined.unite(uses[begin].triangle, uses[k].triangle);
      corners_joined.unite(corner_of(uses[begin].triangle, lo), corner_of(uses[k].triangle, lo));
      corners_joined.unite(corner_of(uses[begin].triangle, hi), corner_of(uses[k].triangle, hi));
    }
    begin = end;
  }

  // A vertex is manifold when its corners form one fan (one class): each
  // vertex keeps the first fan it is seen in, and counts once if another
  // shows up.
  constexpr std::uint32_t k_no_fan = std::numeric_limits<std::uint32_t>::max();
  std::vector<std::uint32_t> fan_of(vertex_count, k_no_fan);
  std::vector<bool> referenced(vertex_count, false), two_fans(vertex_count, false);
  for (std::uint32_t t = 0; t < triangle_count; ++t) {
    if (!combinatorial[t]) continue;
    for (std::uint32_t c = 0; c < 3; ++c) {
      const std::uint32_t v = mesh.triangles[t][c];
      referenced[v] = true;
      const std::uint32_t fan = corners_joined.find(3 * t + c);
      if (fan_of[v] == k_no_fan) {
        fan_of[v] = fan;
      } else if (fan_of[v] != fan && !two_fans[v]) {
        two_fans[v] = true;
        ++check.non_manifold_vertices;
      }
    }
  }

  for (std::size_t v = 0; v < vertex_count; ++v)
    if (on_boundary[v] && boundary_joined.find(v) == v) ++check.boundary_loops;

  // Components, and the signed volume each one encloses.
  const std::size_t combinatorial_count =
      static_cast<std::size_t>(std::count(combinatorial.begin(), combinatorial.end(), true));
  std::vector<std::size_t> component_of(triangle_count, 0);
  std::vector<double> component_volume;
  {
    std::vector<std::size_t> index(triangle_count, std::numeric_limits<std::size_t>::max());
    for (std::size_t t = 0; t < triangle_count; ++t) {
      if (!combinatorial[t]) continue;
      const std::size_t root = triangles_joined.find(t);
      if (index[root] == std::numeric_limits<std::size_t>::max()) {
        index[root] = component_volume.size();
        component_volume.push_back(0.0);
      }
      component_of[t] = index[root];
    }
  }
  check.components = component_volume.size();

  // Volume relative to the centre of the bounding box keeps the products small
  // for parts far from the machine origin.
  Point3 origin{};
  if (vertex_count > 0) {
    Point3 lo = mesh.vertices[0], hi = mesh.vertices[0];
    for (const auto& v : mesh.vertices) {
      lo = {std::min(lo.x, v.x), std::min(lo.y, v.y), std::min(lo.z, v.z)};
      hi = {std::max(hi.x, v.x), std::max(hi.y, v.y), std::max(hi.z, v.z)};
    }
    origin = {(lo.x + hi.x) / 2, (lo.y + hi.y) / 2, (lo.z + hi.z) / 2};
  }
  for (std::size_t t = 0; t < triangle_count; ++t) {
    const auto& tri = mesh.triangles[t];
    const Point3& p = mesh.vertices[tri[0]];
    const Point3& q = mesh.vertices[tri[1]];
    const Point3& r = mesh.vertices[tri[2]];
    const double ax = p.x - origin.x, ay = p.y - origin.y, az = p.z - origin.z;
    const double bx = q.x - origin.x, by = q.y - origin.y, bz = q.z - origin.z;
    const double cx = r.x - origin.x, cy = r.y - origin.y, cz = r.z - origin.z;
    const double ux = bx - ax, uy = by - ay, uz = bz - az;
    const double vx = cx - ax, vy = cy - ay, vz = cz - az;
    const double nx = uy * vz - uz * vy, ny = uz * vx - ux * vz, nz = ux * vy - uy * vx;
    check.area += 0.5 * std::sqrt(nx * nx + ny * ny + nz * nz);
    const double six_volume = ax * (by * cz - bz * cy) - ay * (bx * cz - bz * cx) + az * (bx * cy - by * cx);
    check.volume += six_volume / 6.0;
    if (combinatorial[t]) component_volume[component_of[t]] += six_volume / 6.0;
  }

  if (self_intersections)
    for_each_self_intersection(
        mesh, [&](std::uint32_t t) { return static_cast<bool>(usable[t]); },
        [&](std::uint32_t, std::uint32_t) { ++check.self_intersections; });
  check.closed = combinatorial_count > 0 && check.boundary_edges == 0;
  check.manifold = check.non_manifold_edges == 0 && check.non_manifold_vertices == 0;
  check.oriented = check.oriented && check.manifold;
  check.outward = check.closed && check.oriented &&
                  std::all_of(component_volume.begin(), component_volume.end(), [](double v) { return v > 0; });

  // Euler characteristic of the surface the triangles form: vertices that no
  // triangle uses are not part of it.
  const auto used_vertices = static_cast<long>(std::count(referenced.begin(), referenced.end(), true));
  check.unreferenced_vertices = vertex_count - static_cast<std::size_t>(used_vertices);
  check.euler_characteristic =
      used_vertices - static_cast<long>(check.edges) + static_cast<long>(combinatorial_count);
  // Each closed orientable component has chi = 2 - 2g, so the total genus is
  // C - chi / 2. An odd chi means a non-orientable surface: no genus.
  if (check.closed && check.manifold && check.euler_characteristic % 2 == 0)
    check.genus = static_cast<long>(check.components) - check.euler_characteristic / 2;
  return check;
}

}  // namespace

MeshCheck check_mesh(const TriangleMesh& mesh) { return run_check(mesh, true); }

MeshCheck check_mesh_topology(const TriangleMesh& mesh) { return run_check(mesh, false); }

namespace {

std::vector<std::pair<std::uint32_t, std::uint32_t>> intersecting_pairs(const TriangleMesh& mesh,
                                                                        const std::vector<bool>* among,
                                                                        const std::vector<std::uint32_t>* sheet = nullptr) {
  for (const auto& t : mesh.triangles)
    for (std::uint32_t v : t)
      if (v >= mesh.vertices.size())
        throw std::invalid_argument("intersecting_triangles: a triangle refers to vertex " + std::to_string(v) + " of " +
                                    std::to_string(mesh.vertices.size()));
  if (among != nullptr && among->size() != mesh.triangles.size())
    throw std::invalid_argument("intersecting_triangles: one flag per triangle");
  if (sheet != nullptr && sheet->size() != mesh.triangles.size())
    throw std::invalid_argument("intersecting_triangles: one sheet per triangle");
  std::vector<std::pair<std::uint32_t, std::uint32_t>> pairs;
  for_each_box_pair(mesh, [&](std::uint32_t t) { return usable_triangle(mesh, t); }, among, [&](std::uint32_t a, std::uint32_t b) {
    if (sheet != nullptr && (*sheet)[a] != 0 && (*sheet)[a] == (*sheet)[b]) return;  // one sheet known not to cross itself
    if (faces_intersect(mesh, mesh.triangles[a], mesh.triangles[b])) pairs.emplace_back(std::min(a, b), std::max(a, b));
  });
  std::sort(pairs.begin(), pairs.end());
  return pairs;
}

}  // namespace

std::vector<std::pair<std::uint32_t, std::uint32_t>> intersecting_triangles(const TriangleMesh& mesh) {
  return intersecting_pairs(mesh, nullptr);
}

std::vector<std::pair<std::uint32_t, std::uint32_t>> intersecting_triangles(const TriangleMesh& mesh,
                                                                            const std::vector<bool>& among) {
  return intersecting_pairs(mesh, &among);
}

std::vector<std::pair<std::uint32_t, std::uint32_t>> intersecting_triangles(const TriangleMesh& mesh,
                                                                            const std::vector<bool>& among,
                                                                            const std::vector<std::uint32_t>& sheet) {
  return intersecting_pairs(mesh, &among, &sheet);
}

double hausdorff_distance(const TriangleMesh& a, const TriangleMesh& b, double precision_mm) {
  if (!(precision_mm > 0)) throw std::invalid_argument("hausdorff_distance: precision_mm must be positive");
  const SurfaceMesh ma = to_surface_mesh(a), mb = to_surface_mesh(b);
  if (ma.number_of_faces() == 0 || mb.number_of_faces() == 0)
    throw std::invalid_argument("hausdorff_distance: both meshes need at least one triangle");
  return CGAL::Polygon_mesh_processing::bounded_error_symmetric_Hausdorff_distance<CGAL::Sequential_tag>(
      ma, mb, precision_mm);
}

}  // namespace lamina::reconstruct
