#pragma once
// The proof on real meshes (issue 3): CGAL's development meshes, sliced
// exactly at generic levels, reconstructed, and measured against the
// original. Shared by tests/reconstruct/dev_meshes_test.cpp (a CI subset)
// and tests/bench/dev_meshes_bench.cpp (the full table).

#include <algorithm>
#include <chrono>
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
  if (precision > 0 && !result.value().mesh.triangles.empty())
    figures.hausdorff_mm = hausdorff_distance(original, result.value().mesh, precision * figures.spacing_mm);
  return figures;
}

}  // namespace lamina::reconstruct::proof
