#include "reconstruct/coverage.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <unordered_map>

#include <CGAL/Fuzzy_sphere.h>
#include <CGAL/Kd_tree.h>
#include <CGAL/Search_traits_3.h>
#include <CGAL/Simple_cartesian.h>

namespace lamina::reconstruct {

namespace {

using Kernel = CGAL::Simple_cartesian<double>;
using Point = Kernel::Point_3;
using Traits = CGAL::Search_traits_3<Kernel>;
using PointTree = CGAL::Kd_tree<Traits>;
using PointSphere = CGAL::Fuzzy_sphere<Traits>;

/// A triangle cut into n x n sub-triangles on its barycentric grid
/// P(i, j) = a + i/n (b - a) + j/n (c - a): "up" ones (i, j) with corners
/// P(i,j), P(i+1,j), P(i,j+1) for i + j < n, "down" ones with corners
/// P(i+1,j), P(i,j+1), P(i+1,j+1) for i + j < n - 1. Row i holds
/// up(i,0), down(i,0), up(i,1), ... : 2 (n - i) - 1 patches.
struct Grid {
  std::size_t first = 0;  ///< index of its first patch
  int n = 0;
  std::size_t row(int i) const { return first + static_cast<std::size_t>(2 * i * n - i * i); }
  std::size_t up(int i, int j) const { return row(i) + static_cast<std::size_t>(2 * j); }
  std::size_t down(int i, int j) const { return row(i) + static_cast<std::size_t>(2 * j + 1); }
};

std::size_t find(std::vector<std::size_t>& parent, std::size_t i) {
  while (parent[i] != i) i = parent[i] = parent[parent[i]];
  return i;
}

void join(std::vector<std::size_t>& parent, std::size_t a, std::size_t b) {
  const std::size_t ra = find(parent, a), rb = find(parent, b);
  if (ra != rb) parent[std::max(ra, rb)] = std::min(ra, rb);
}

/// A patch along a mesh edge, at `t` from the edge's lower vertex index to its higher.
struct EdgePatch {
  double t;
  std::size_t patch;
};

}  // namespace

Coverage measure_coverage(const Nominal& nominal, const std::vector<Point3>& surface_points, double radius_mm,
                          std::size_t max_patches) {
  if (!(radius_mm > 0) || !std::isfinite(radius_mm))
    throw InspectionError("coverage: the radius must be a positive number of mm");
  const TriangleMesh& mesh = nominal.mesh();
  Coverage out;
  out.radius_mm = radius_mm;
  out.nominal_area_mm2 = nominal.report().area_mm2;
  const double area = out.nominal_area_mm2;
  // Patches about half the radius across, fewer and larger on a big nominal.
  const double size =
      std::max(0.5 * radius_mm, std::sqrt(area / (0.433 * static_cast<double>(std::max<std::size_t>(max_patches, 1)))));

  std::vector<Point> centre;
  std::vector<double> piece;                 ///< area of each patch
  std::vector<std::uint32_t> triangle_of;
  std::vector<Grid> grids(mesh.triangles.size());
  for (std::size_t f = 0; f < mesh.triangles.size(); ++f) {
    const auto& t = mesh.triangles[f];
    const Point3& a = mesh.vertices[t[0]];
    const Point3& b = mesh.vertices[t[1]];
    const Point3& c = mesh.vertices[t[2]];
    const double ux = b.x - a.x, uy = b.y - a.y, uz = b.z - a.z;
    const double vx = c.x - a.x, vy = c.y - a.y, vz = c.z - a.z;
    const double nx = uy * vz - uz * vy, ny = uz * vx - ux * vz, nz = ux * vy - uy * vx;
    const double triangle_area = 0.5 * std::sqrt(nx * nx + ny * ny + nz * nz);
    grids[f].first = centre.size();
    if (!(triangle_area > 0)) continue;
    const double longest = std::sqrt(std::max({ux * ux + uy * uy + uz * uz, vx * vx + vy * vy + vz * vz,
                                               (c.x - b.x) * (c.x - b.x) + (c.y - b.y) * (c.y - b.y) + (c.z - b.z) * (c.z - b.z)}));
    // n x n sub-triangles; a sliver gets no more than its area asks for.
    const double by_edge = std::ceil(longest / size);
    const double by_area = std::ceil(2 * std::sqrt(triangle_area) / size) + 1;
    const int n = static_cast<int>(std::clamp(std::min(by_edge, by_area), 1.0, 4096.0));
    grids[f].n = n;
    const double each = triangle_area / (static_cast<double>(n) * n);
    auto at = [&](double i, double j) {
      return Point(a.x + (i * ux + j * vx) / n, a.y + (i * uy + j * vy) / n, a.z + (i * uz + j * vz) / n);
    };
    for (int i = 0; i < n; ++i)
      for (int j = 0; i + j < n; ++j) {
        centre.push_back(at(i + 1.0 / 3, j + 1.0 / 3));
        if (i + j < n - 1) centre.push_back(at(i + 2.0 / 3, j + 2.0 / 3));
      }
    piece.resize(centre.size(), each);
    triangle_of.resize(centre.size(), static_cast<std::uint32_t>(f));
  }

  // Measured: a surface point within the radius of the patch's centre.
  std::vector<Point> scan;
  scan.reserve(surface_points.size());
  for (const auto& p : surface_points) scan.emplace_back(p.x, p.y, p.z);
  // CGAL's tree asserts it has points: without any, every patch is open.
  PointTree hits(scan.begin(), scan.end());
  if (!scan.empty()) hits.build();
  std::vector<char> open(centre.size(), 0);
  std::size_t open_count = 0;
  for (std::size_t k = 0; k < centre.size(); ++k) {
    if (!scan.empty() && hits.search_any_point(PointSphere(centre[k], radius_mm))) continue;
    open[k] = 1;
    ++open_count;
    out.not_measured_area_mm2 += piece[k];
  }
  if (open_count == 0) return out;

  // Regions: open patches that share a side, within a triangle on its grid,
  // across a mesh edge where they lie next to each other along it.
  std::vector<std::size_t> parent(centre.size());
  std::iota(parent.begin(), parent.end(), std::size_t{0});
  std::unordered_map<std::uint64_t, std::vector<EdgePatch>> along;
  for (std::size_t f = 0; f < mesh.triangles.size(); ++f) {
    const Grid& g = grids[f];
    const int n = g.n;
    if (n == 0) continue;
    const auto& t = mesh.triangles[f];
    for (int i = 0; i < n; ++i)
      for (int j = 0; i + j < n; ++j) {
        const std::size_t up = g.up(i, j);
        if (!open[up]) continue;
        if (i + j < n - 1 && open[g.down(i, j)]) join(parent, up, g.down(i, j));
        if (i > 0 && open[g.down(i - 1, j)]) join(parent, up, g.down(i - 1, j));
        if (j > 0 && open[g.down(i, j - 1)]) join(parent, up, g.down(i, j - 1));
        // On the triangle's sides: edge (v0, v1) at j = 0, (v0, v2) at i = 0, (v1, v2) at i + j = n - 1.
        auto on_edge = [&](std::uint32_t from, std::uint32_t to, double t_from_to) {
          const std::uint64_t key = (static_cast<std::uint64_t>(std::min(from, to)) << 32) | std::max(from, to);
          along[key].push_back({from < to ? t_from_to : 1 - t_from_to, up});
        };
        if (j == 0) on_edge(t[0], t[1], (i + 0.5) / n);
        if (i == 0) on_edge(t[0], t[2], (j + 0.5) / n);
        if (i + j == n - 1) on_edge(t[1], t[2], (j + 0.5) / n);
      }
  }
  for (auto& [key, patches] : along) {
    if (patches.size() < 2) continue;
    const Point3& p = mesh.vertices[key >> 32];
    const Point3& q = mesh.vertices[key & 0xffffffffu];
    const double length = std::sqrt((p.x - q.x) * (p.x - q.x) + (p.y - q.y) * (p.y - q.y) + (p.z - q.z) * (p.z - q.z));
    std::sort(patches.begin(), patches.end(), [](const EdgePatch& a, const EdgePatch& b) { return a.t < b.t; });
    // Neighbours along the edge (either side) no further apart than about two patches.
    for (std::size_t k = 0; k + 1 < patches.size(); ++k)
      if ((patches[k + 1].t - patches[k].t) * length <= 2 * size) join(parent, patches[k].patch, patches[k + 1].patch);
  }

  std::vector<std::size_t> region_of(centre.size(), static_cast<std::size_t>(-1));
  std::vector<Point3> weighted_centre, weighted_normal;
  std::vector<Point3> face_normal(mesh.triangles.size());
  for (std::size_t f = 0; f < mesh.triangles.size(); ++f) {
    const auto& t = mesh.triangles[f];
    const Point3& a = mesh.vertices[t[0]];
    const Point3& b = mesh.vertices[t[1]];
    const Point3& c = mesh.vertices[t[2]];
    const double ux = b.x - a.x, uy = b.y - a.y, uz = b.z - a.z, vx = c.x - a.x, vy = c.y - a.y, vz = c.z - a.z;
    Point3 n{uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx};
    const double len = std::sqrt(n.x * n.x + n.y * n.y + n.z * n.z);
    face_normal[f] = len > 0 ? Point3{n.x / len, n.y / len, n.z / len} : Point3{0, 0, 0};
  }
  for (std::size_t k = 0; k < centre.size(); ++k) {
    if (!open[k]) continue;
    const std::size_t root = find(parent, k);
    if (region_of[root] == static_cast<std::size_t>(-1)) {
      region_of[root] = out.regions.size();
      out.regions.emplace_back();
      weighted_centre.push_back({0, 0, 0});
      weighted_normal.push_back({0, 0, 0});
    }
    const std::size_t r = region_of[root];
    NotMeasuredRegion& region = out.regions[r];
    const double a = piece[k];
    region.area_mm2 += a;
    const Point3 c{centre[k].x(), centre[k].y(), centre[k].z()};
    region.box.add(c);
    weighted_centre[r] = {weighted_centre[r].x + a * c.x, weighted_centre[r].y + a * c.y, weighted_centre[r].z + a * c.z};
    const Point3& n = face_normal[triangle_of[k]];
    weighted_normal[r] = {weighted_normal[r].x + a * n.x, weighted_normal[r].y + a * n.y, weighted_normal[r].z + a * n.z};
  }
  for (std::size_t r = 0; r < out.regions.size(); ++r) {
    auto& region = out.regions[r];
    const double a = region.area_mm2;
    region.centroid = {weighted_centre[r].x / a, weighted_centre[r].y / a, weighted_centre[r].z / a};
    const Point3& n = weighted_normal[r];
    const double len = std::sqrt(n.x * n.x + n.y * n.y + n.z * n.z);
    region.normal = len > 0 ? Point3{n.x / len, n.y / len, n.z / len} : Point3{0, 0, 0};
  }
  std::sort(out.regions.begin(), out.regions.end(),
            [](const NotMeasuredRegion& a, const NotMeasuredRegion& b) { return a.area_mm2 > b.area_mm2; });
  return out;
}

}  // namespace lamina::reconstruct
