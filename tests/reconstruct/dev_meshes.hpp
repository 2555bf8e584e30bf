#pragma once
// The proof on real meshes (issue 3): CGAL's development meshes, sliced
// exactly at generic levels, reconstructed, and measured against the
// original. Shared by tests/reconstruct/dev_meshes_test.cpp (a CI subset)
// and tests/bench/dev_meshes_bench.cpp (the full table).

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstddef>
#include <filesystem>
#include <ostream>
#include <string>

#include "reconstruct/mesh_check.hpp"
#include "reconstruct/mesh_io.hpp"
#include "reconstruct/skin.hpp"
#include "reconstruct/slice.hpp"

namespace lamina::reconstruct::proof {

struct DevMesh {
  const char* name;
  long genus;              ///< read from the data (tests/reconstruct/mesh_check_test.cpp checks it)
  std::size_t components;
};

inline void PrintTo(const DevMesh& m, std::ostream* os) { *os << m.name; }

inline constexpr DevMesh k_dev_meshes[] = {
    {"sphere966", 0, 1}, {"handle", 0, 1}, {"rotor_small", 1, 1}, {"knot1", 1, 1},
    {"femur", 2, 1},     {"elephant", 3, 1}, {"couplingdown", 9, 1},
};

/// CGAL's meshes come in arbitrary units (most fit a unit box, sphere966 has
/// radius 10); a real part is tens of mm. Each is scaled about the origin so
/// that its largest bounding-box extent is this many mm.
inline constexpr double k_part_size_mm = 100.0;

inline TriangleMesh load_dev_mesh(const std::string& name) {
  TriangleMesh mesh = read_mesh_file(std::filesystem::path(LAMINA_CGAL_MESHES) / (name + ".off"));
  Point3 lo = mesh.vertices.front(), hi = lo;
  for (const auto& v : mesh.vertices) {
    lo = {std::min(lo.x, v.x), std::min(lo.y, v.y), std::min(lo.z, v.z)};
    hi = {std::max(hi.x, v.x), std::max(hi.y, v.y), std::max(hi.z, v.z)};
  }
  const double scale = k_part_size_mm / std::max({hi.x - lo.x, hi.y - lo.y, hi.z - lo.z});
  for (auto& v : mesh.vertices) v = {v.x * scale, v.y * scale, v.z * scale};
  return mesh;
}

/// How close the contours let any surface come to the original: a surface
/// that stays, in each slab, over the material of the slab's two levels (a
/// step at mid-slab, or any sheet between the two regions) is at least
///   min over slabs of hypot(plan distance to that material, height outside the slab)
/// from a point of the original. The largest over the original's vertices,
/// mm: a feature that lies between two levels, beyond both levels'
/// material, is seen by no contour, and when this exceeds one spacing the
/// Hausdorff bound is out of reach at these levels.
inline double unseen_feature_mm(const TriangleMesh& original, const Slices& slices) {
  std::vector<const RawLevel*> levels;
  for (const auto& level : slices.contours.levels) levels.push_back(&level);
  std::sort(levels.begin(), levels.end(), [](const RawLevel* a, const RawLevel* b) { return a->z < b->z; });
  // Plan distance from (x, y) to a level's material (0 inside, even-odd).
  auto distance = [](const RawLevel& level, double x, double y) {
    bool inside = false;
    double best = 1e300;
    for (const auto& contour : level.contours) {
      const auto& c = contour.points;
      for (std::size_t i = 0, j = c.size() - 1; i < c.size(); j = i++) {
        if ((c[i].y > y) != (c[j].y > y) && x < (c[j].x - c[i].x) * (y - c[i].y) / (c[j].y - c[i].y) + c[i].x)
          inside = !inside;
        const double dx = c[i].x - c[j].x, dy = c[i].y - c[j].y, length2 = dx * dx + dy * dy;
        const double t = length2 > 0 ? std::clamp(((x - c[j].x) * dx + (y - c[j].y) * dy) / length2, 0.0, 1.0) : 0.0;
        best = std::min(best, std::hypot(x - c[j].x - t * dx, y - c[j].y - t * dy));
      }
    }
    return inside ? 0.0 : best;
  };
  double worst = 0;
  if (levels.size() < 2) return worst;
  for (const Point3& p : original.vertices) {
    // The slab holding p (or the end one), then outwards while nearer in height.
    std::size_t s = 0;
    while (s + 2 < levels.size() && levels[s + 1]->z < p.z) ++s;
    double best = 1e300;
    for (std::size_t step = 0; step < 2 * levels.size(); ++step) {
      const long k = static_cast<long>(s) + (step % 2 ? -1 : 1) * static_cast<long>((step + 1) / 2);
      if (k < 0 || k + 1 >= static_cast<long>(levels.size())) continue;
      const RawLevel& lower = *levels[static_cast<std::size_t>(k)];
      const RawLevel& upper = *levels[static_cast<std::size_t>(k) + 1];
      const double dz = p.z < lower.z ? lower.z - p.z : p.z > upper.z ? p.z - upper.z : 0.0;
      if (dz >= best) continue;
      best = std::min(best, std::hypot(std::min(distance(lower, p.x, p.y), distance(upper, p.x, p.y)), dz));
    }
    worst = std::max(worst, best);
  }
  return worst;
}

struct Figures {
  std::size_t levels = 0;
  double spacing_mm = 0;
  std::size_t points = 0;            ///< contour points in all levels
  std::size_t open_sections = 0;     ///< from the slicer: 0 for a closed mesh
  bool reconstructed = false;
  std::string error;                 ///< when not reconstructed
  MeshCheck check;
  std::size_t ambiguous_slabs = 0;
  double hausdorff_mm = -1;          ///< symmetric, -1 when not measured
  double unseen_mm = -1;             ///< unseen_feature_mm: what no surface over the levels' material beats
  double reconstruct_ms = 0;
};

/// Slices `original` at `levels` generic levels, reconstructs, checks;
/// measures the Hausdorff distance to `precision` times the level spacing
/// (0: not measured).
inline Figures prove(const TriangleMesh& original, std::size_t levels, double precision = 0.02) {
  Figures figures;
  figures.levels = levels;
  const std::vector<double> z = generic_levels(original, levels);
  double lo = original.vertices.front().z, hi = lo;
  for (const auto& v : original.vertices) lo = std::min(lo, v.z), hi = std::max(hi, v.z);
  figures.spacing_mm = (hi - lo) / static_cast<double>(levels);
  const Slices slices = slice_mesh(original, z);
  figures.open_sections = slices.open_polylines;
  for (const auto& level : slices.contours.levels)
    for (const auto& contour : level.contours) figures.points += contour.points.size();
  const auto start = std::chrono::steady_clock::now();
  auto result = reconstruct(slices.contours);
  figures.reconstruct_ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  if (!result) {
    figures.error = result.error().message;
    return figures;
  }
  figures.reconstructed = true;
  figures.check = check_mesh(result.value().mesh);
  figures.ambiguous_slabs = result.value().report.ambiguous_slabs;
  if (precision > 0 && !result.value().mesh.triangles.empty()) {
    figures.hausdorff_mm = hausdorff_distance(original, result.value().mesh, precision * figures.spacing_mm);
    figures.unseen_mm = unseen_feature_mm(original, slices);
  }
  return figures;
}

}  // namespace lamina::reconstruct::proof
