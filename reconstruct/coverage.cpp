#include "reconstruct/coverage.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>

#include <CGAL/Fuzzy_sphere.h>
#include <CGAL/Kd_tree.h>
#include <CGAL/Search_traits_3.h>
#include <CGAL/Search_traits_adapter.h>
#include <CGAL/Simple_cartesian.h>
#include <CGAL/property_map.h>

namespace lamina::reconstruct {

namespace {

using Kernel = CGAL::Simple_cartesian<double>;
using Point = Kernel::Point_3;
using Traits = CGAL::Search_traits_3<Kernel>;
using PointTree = CGAL::Kd_tree<Traits>;
using PointSphere = CGAL::Fuzzy_sphere<Traits>;
/// Patches found by index: the tree holds indices, the map gives their centres.
using IndexMap = CGAL::Pointer_property_map<Point>::type;
using IndexTraits = CGAL::Search_traits_adapter<std::size_t, IndexMap, Traits>;
using IndexTree = CGAL::Kd_tree<IndexTraits>;
using IndexSphere = CGAL::Fuzzy_sphere<IndexTraits>;

struct Patch {
  Point centre;
  double area = 0;
  std::uint32_t triangle = 0;
};

std::size_t find(std::vector<std::size_t>& parent, std::size_t i) {
  while (parent[i] != i) i = parent[i] = parent[parent[i]];
  return i;
}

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
  const double size = std::max(0.5 * radius_mm, std::sqrt(area / (0.433 * static_cast<double>(std::max<std::size_t>(max_patches, 1)))));

  std::vector<Patch> patches;
  patches.reserve(std::min<std::size_t>(max_patches + mesh.triangles.size(), 2 * max_patches + 1024));
  for (std::size_t f = 0; f < mesh.triangles.size(); ++f) {
    const auto& t = mesh.triangles[f];
    const Point3& a = mesh.vertices[t[0]];
    const Point3& b = mesh.vertices[t[1]];
    const Point3& c = mesh.vertices[t[2]];
    const double ux = b.x - a.x, uy = b.y - a.y, uz = b.z - a.z;
    const double vx = c.x - a.x, vy = c.y - a.y, vz = c.z - a.z;
    const double nx = uy * vz - uz * vy, ny = uz * vx - ux * vz, nz = ux * vy - uy * vx;
    const double triangle_area = 0.5 * std::sqrt(nx * nx + ny * ny + nz * nz);
    if (!(triangle_area > 0)) continue;
    const double longest = std::sqrt(std::max({ux * ux + uy * uy + uz * uz, vx * vx + vy * vy + vz * vz,
                                               (c.x - b.x) * (c.x - b.x) + (c.y - b.y) * (c.y - b.y) + (c.z - b.z) * (c.z - b.z)}));
    // n x n sub-triangles; a sliver gets no more than its area asks for.
    const double by_edge = std::ceil(longest / size);
    const double by_area = std::ceil(2 * std::sqrt(triangle_area) / size) + 1;
    const int n = static_cast<int>(std::clamp(std::min(by_edge, by_area), 1.0, 4096.0));
    const double piece = triangle_area / (static_cast<double>(n) * n);
    auto at = [&](double i, double j) {
      return Point(a.x + (i * ux + j * vx) / n, a.y + (i * uy + j * vy) / n, a.z + (i * uz + j * vz) / n);
    };
    for (int i = 0; i < n; ++i)
      for (int j = 0; i + j < n; ++j) {
        patches.push_back({at(i + 1.0 / 3, j + 1.0 / 3), piece, static_cast<std::uint32_t>(f)});
        if (i + j < n - 1) patches.push_back({at(i + 2.0 / 3, j + 2.0 / 3), piece, static_cast<std::uint32_t>(f)});
      }
  }

  std::vector<Point> scan;
  scan.reserve(surface_points.size());
  for (const auto& p : surface_points) scan.emplace_back(p.x, p.y, p.z);
  PointTree hits(scan.begin(), scan.end());
  hits.build();
  std::vector<Point> open_centres;
  std::vector<std::size_t> open;  // patches no hit reached
  for (std::size_t i = 0; i < patches.size(); ++i) {
    if (!scan.empty() && hits.search_any_point(PointSphere(patches[i].centre, radius_mm))) continue;
    open.push_back(i);
    open_centres.push_back(patches[i].centre);
    out.not_measured_area_mm2 += patches[i].area;
  }
  if (open.empty()) return out;

  // Regions: patches closer than 1.5 patch sizes are joined.
  std::vector<std::size_t> keys(open.size());
  std::iota(keys.begin(), keys.end(), std::size_t{0});
  const IndexMap map(open_centres.data());
  IndexTree tree(keys.begin(), keys.end(), IndexTree::Splitter(), IndexTraits(map));
  tree.build();
  std::vector<std::size_t> parent(open.size());
  std::iota(parent.begin(), parent.end(), std::size_t{0});
  std::vector<std::size_t> near;
  for (std::size_t k = 0; k < open.size(); ++k) {
    near.clear();
    tree.search(std::back_inserter(near), IndexSphere(open_centres[k], 1.5 * size, 0, IndexTraits(map)));
    for (std::size_t other : near) {
      const std::size_t r1 = find(parent, k), r2 = find(parent, other);
      if (r1 != r2) parent[std::max(r1, r2)] = std::min(r1, r2);
    }
  }
  std::vector<std::size_t> region_of(open.size(), static_cast<std::size_t>(-1));
  std::vector<Point3> weighted_centre, weighted_normal;
  for (std::size_t k = 0; k < open.size(); ++k) {
    const std::size_t root = find(parent, k);
    if (region_of[root] == static_cast<std::size_t>(-1)) {
      region_of[root] = out.regions.size();
      out.regions.emplace_back();
      weighted_centre.push_back({0, 0, 0});
      weighted_normal.push_back({0, 0, 0});
    }
    const std::size_t r = region_of[root];
    const Patch& patch = patches[open[k]];
    NotMeasuredRegion& region = out.regions[r];
    region.area_mm2 += patch.area;
    const Point3 centre{patch.centre.x(), patch.centre.y(), patch.centre.z()};
    region.box.add(centre);
    weighted_centre[r] = {weighted_centre[r].x + patch.area * centre.x, weighted_centre[r].y + patch.area * centre.y,
                          weighted_centre[r].z + patch.area * centre.z};
    const auto& t = mesh.triangles[patch.triangle];
    const Point3& a = mesh.vertices[t[0]];
    const Point3& b = mesh.vertices[t[1]];
    const Point3& c = mesh.vertices[t[2]];
    const double ux = b.x - a.x, uy = b.y - a.y, uz = b.z - a.z, vx = c.x - a.x, vy = c.y - a.y, vz = c.z - a.z;
    Point3 n{uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx};
    const double len = std::sqrt(n.x * n.x + n.y * n.y + n.z * n.z);
    if (len > 0) n = {n.x / len, n.y / len, n.z / len};
    weighted_normal[r] = {weighted_normal[r].x + patch.area * n.x, weighted_normal[r].y + patch.area * n.y,
                          weighted_normal[r].z + patch.area * n.z};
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
