#include "reconstruct/mesh_check.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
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

class UnionFind {
 public:
  explicit UnionFind(std::size_t n) : parent_(n) { std::iota(parent_.begin(), parent_.end(), std::size_t{0}); }
  std::size_t find(std::size_t i) {
    while (parent_[i] != i) {
      parent_[i] = parent_[parent_[i]];  // path halving
      i = parent_[i];
    }
    return i;
  }
  void unite(std::size_t a, std::size_t b) {
    a = find(a);
    b = find(b);
    if (a != b) parent_[std::max(a, b)] = std::min(a, b);
  }

 private:
  std::vector<std::size_t> parent_;
};

bool has_repeated_index(const Triangle& t) { return t[0] == t[1] || t[1] == t[2] || t[0] == t[2]; }

/// One side of a triangle, keyed by its sorted vertex pair.
struct EdgeUse {
  std::uint64_t key;       ///< (min << 32) | max
  std::uint32_t triangle;  ///< index into mesh.triangles
  std::uint8_t corner;     ///< local index of the edge's first vertex (directed a->b = corner, corner+1)
  bool forward;            ///< true when the triangle walks the edge min -> max
};

/// Do two non-degenerate triangles of the soup intersect other than along
/// what they share? Same rules as CGAL's PMP::self_intersections, applied to
/// vertex indices so that non-manifold soups can be checked too (PMP needs a
/// valid halfedge graph).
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
  const auto p = [&](std::uint32_t v) { return to_cgal(mesh.vertices[v]); };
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
    return CGAL::coplanar(p(e0), p(e1), p(oa), p(ob)) &&
           CGAL::coplanar_orientation(p(e0), p(e1), p(oa), p(ob)) == CGAL::POSITIVE;
  }
  const Kernel::Triangle_3 ta(p(a[0]), p(a[1]), p(a[2]));
  const Kernel::Triangle_3 tb(p(b[0]), p(b[1]), p(b[2]));
  if (shared == 1) {
    // They meet at the shared vertex; anything more shows as the opposite
    // side of one crossing the other triangle.
    const Kernel::Segment_3 sa(p(a[(ia + 1) % 3]), p(a[(ia + 2) % 3]));
    const Kernel::Segment_3 sb(p(b[(ib + 1) % 3]), p(b[(ib + 2) % 3]));
    return CGAL::do_intersect(ta, sb) || CGAL::do_intersect(tb, sa);
  }
  return CGAL::do_intersect(ta, tb);
}

// Calls found(a, b) for each intersecting pair of usable triangles with at
// least one of them in `among` (nullptr: all of them).
template <typename Found>
void for_each_self_intersection(const TriangleMesh& mesh, const std::vector<bool>& usable, Found&& found,
                                const std::vector<bool>* among = nullptr) {
  using Box = CGAL::Box_intersection_d::Box_with_info_d<double, 3, std::uint32_t>;
  std::vector<Box> boxes, others;  // in `among`; not in it
  boxes.reserve(mesh.triangles.size());
  for (std::uint32_t t = 0; t < mesh.triangles.size(); ++t) {
    if (!usable[t]) continue;
    const auto& tri = mesh.triangles[t];
    const CGAL::Bbox_3 box = to_cgal(mesh.vertices[tri[0]]).bbox() + to_cgal(mesh.vertices[tri[1]]).bbox() +
                             to_cgal(mesh.vertices[tri[2]]).bbox();
    (among == nullptr || (*among)[t] ? boxes : others).emplace_back(box, t);
  }
  const auto test = [&](const Box& a, const Box& b) {
    if (faces_intersect(mesh, mesh.triangles[a.info()], mesh.triangles[b.info()])) found(a.info(), b.info());
  };
  CGAL::box_self_intersection_d<CGAL::Sequential_tag>(boxes.begin(), boxes.end(), test);
  if (!others.empty() && !boxes.empty())
    CGAL::box_intersection_d<CGAL::Sequential_tag>(boxes.begin(), boxes.end(), others.begin(), others.end(), test);
}

std::vector<bool> usable_triangles(const TriangleMesh& mesh) {
  std::vector<bool> usable(mesh.triangles.size());
  for (std::size_t t = 0; t < mesh.triangles.size(); ++t) {
    const auto& tri = mesh.triangles[t];
    usable[t] = !has_repeated_index(tri) && !CGAL::collinear(to_cgal(mesh.vertices[tri[0]]), to_cgal(mesh.vertices[tri[1]]),
                                                             to_cgal(mesh.vertices[tri[2]]));
  }
  return usable;
}

}  // namespace

MeshCheck check_mesh(const TriangleMesh& mesh) {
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

  // A vertex is manifold when its corners form one fan (one class).
  std::vector<std::pair<std::uint32_t, std::size_t>> vertex_fans;
  vertex_fans.reserve(3 * triangle_count);
  std::vector<bool> referenced(vertex_count, false);
  for (std::uint32_t t = 0; t < triangle_count; ++t) {
    if (!combinatorial[t]) continue;
    for (std::uint32_t c = 0; c < 3; ++c) {
      const std::uint32_t v = mesh.triangles[t][c];
      referenced[v] = true;
      vertex_fans.emplace_back(v, corners_joined.find(3 * std::size_t{t} + c));
    }
  }
  std::sort(vertex_fans.begin(), vertex_fans.end());
  vertex_fans.erase(std::unique(vertex_fans.begin(), vertex_fans.end()), vertex_fans.end());
  for (std::size_t i = 1; i < vertex_fans.size(); ++i)
    if (vertex_fans[i].first == vertex_fans[i - 1].first &&
        (i < 2 || vertex_fans[i - 2].first != vertex_fans[i].first))
      ++check.non_manifold_vertices;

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

  for_each_self_intersection(mesh, usable, [&](std::uint32_t, std::uint32_t) { ++check.self_intersections; });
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

namespace {

std::vector<std::pair<std::uint32_t, std::uint32_t>> intersecting_pairs(const TriangleMesh& mesh,
                                                                        const std::vector<bool>* among) {
  for (const auto& t : mesh.triangles)
    for (std::uint32_t v : t)
      if (v >= mesh.vertices.size())
        throw std::invalid_argument("intersecting_triangles: a triangle refers to vertex " + std::to_string(v) + " of " +
                                    std::to_string(mesh.vertices.size()));
  if (among != nullptr && among->size() != mesh.triangles.size())
    throw std::invalid_argument("intersecting_triangles: one flag per triangle");
  std::vector<std::pair<std::uint32_t, std::uint32_t>> pairs;
  for_each_self_intersection(
      mesh, usable_triangles(mesh),
      [&](std::uint32_t a, std::uint32_t b) { pairs.emplace_back(std::min(a, b), std::max(a, b)); }, among);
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

double hausdorff_distance(const TriangleMesh& a, const TriangleMesh& b, double precision_mm) {
  if (!(precision_mm > 0)) throw std::invalid_argument("hausdorff_distance: precision_mm must be positive");
  const SurfaceMesh ma = to_surface_mesh(a), mb = to_surface_mesh(b);
  if (ma.number_of_faces() == 0 || mb.number_of_faces() == 0)
    throw std::invalid_argument("hausdorff_distance: both meshes need at least one triangle");
  return CGAL::Polygon_mesh_processing::bounded_error_symmetric_Hausdorff_distance<CGAL::Sequential_tag>(
      ma, mb, precision_mm);
}

}  // namespace lamina::reconstruct
