#pragma once
// Parts for the inspection tests, generated: none has a rotational symmetry,
// every one has surfaces that face up or down a little, so that a scan in
// horizontal levels pins down all six directions of a best fit. Plus what the
// tests do to them: a smooth bump, a rigid motion, a scan in levels with
// probe noise.

#include <algorithm>
#include <array>
#include <cmath>
#include <filesystem>
#include <map>
#include <numbers>
#include <random>
#include <string>
#include <vector>

#include "reconstruct/inspection.hpp"
#include "reconstruct/mesh.hpp"
#include "reconstruct/mesh_io.hpp"
#include "reconstruct/slice.hpp"

namespace lamina::reconstruct::test {

inline Point3 operator+(const Point3& a, const Point3& b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
inline Point3 operator-(const Point3& a, const Point3& b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
inline Point3 operator*(double s, const Point3& a) { return {s * a.x, s * a.y, s * a.z}; }
inline double dot3(const Point3& a, const Point3& b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
inline Point3 cross3(const Point3& a, const Point3& b) {
  return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}
inline double norm3(const Point3& a) { return std::sqrt(dot3(a, a)); }
inline Point3 unit3(const Point3& a) { return (1 / norm3(a)) * a; }

/// Splits every triangle into four (edge midpoints shared).
inline TriangleMesh subdivide(const TriangleMesh& mesh) {
  TriangleMesh out;
  out.vertices = mesh.vertices;
  std::map<std::pair<std::uint32_t, std::uint32_t>, std::uint32_t> midpoint;
  auto mid = [&](std::uint32_t a, std::uint32_t b) {
    const auto key = std::minmax(a, b);
    auto [it, added] = midpoint.try_emplace({key.first, key.second}, static_cast<std::uint32_t>(out.vertices.size()));
    if (added) out.vertices.push_back(0.5 * (out.vertices[a] + out.vertices[b]));
    return it->second;
  };
  for (const auto& t : mesh.triangles) {
    const std::uint32_t ab = mid(t[0], t[1]), bc = mid(t[1], t[2]), ca = mid(t[2], t[0]);
    out.triangles.push_back({t[0], ab, ca});
    out.triangles.push_back({ab, t[1], bc});
    out.triangles.push_back({ca, bc, t[2]});
    out.triangles.push_back({ab, bc, ca});
  }
  return out;
}

/// An icosphere of unit radius, `levels` times subdivided, vertices on the sphere.
inline TriangleMesh unit_icosphere(int levels) {
  const double p = (1 + std::sqrt(5.0)) / 2;
  TriangleMesh m;
  m.vertices = {{-1, p, 0}, {1, p, 0}, {-1, -p, 0}, {1, -p, 0}, {0, -1, p}, {0, 1, p},
                {0, -1, -p}, {0, 1, -p}, {p, 0, -1}, {p, 0, 1}, {-p, 0, -1}, {-p, 0, 1}};
  m.triangles = {{0, 11, 5}, {0, 5, 1},  {0, 1, 7},   {0, 7, 10}, {0, 10, 11}, {1, 5, 9}, {5, 11, 4},
                 {11, 10, 2}, {10, 7, 6}, {7, 1, 8},  {3, 9, 4},  {3, 4, 2},   {3, 2, 6}, {3, 6, 8},
                 {3, 8, 9},  {4, 9, 5},  {2, 4, 11},  {6, 2, 10}, {8, 6, 7},   {9, 8, 1}};
  for (int i = 0; i < levels; ++i) m = subdivide(m);
  for (auto& v : m.vertices) v = unit3(v);
  return m;
}

/// A smooth, star-shaped lump with three different extents and wobbles set
/// by `seed`: no symmetry, surfaces of every slope. Bounding-box bottom
/// centre near the origin. Edges about 0.6-1 mm at 60 mm.
inline TriangleMesh make_blob(unsigned seed, double size_mm = 60, int subdivisions = 6) {
  std::mt19937 random(seed);
  std::uniform_real_distribution<double> u(0, 1);
  const double ax = 0.5 * size_mm, ay = (0.32 + 0.1 * u(random)) * size_mm, az = (0.22 + 0.08 * u(random)) * size_mm;
  double k[3][4];
  for (auto& row : k)
    for (double& c : row) c = u(random);
  TriangleMesh m = unit_icosphere(subdivisions);
  for (auto& v : m.vertices) {
    const double r = 1 + 0.12 * std::sin(2 + 3 * k[0][0] * v.x + 2 * k[0][1] * v.y + 6 * k[0][2]) *
                             std::cos(1.5 * k[0][3] * v.z + 2 * v.y) +
                     0.08 * std::sin(3 * v.z + 2.5 * k[1][0] * v.x + 6 * k[1][1]) +
                     0.05 * std::cos(4 * k[1][2] * v.y * v.x + 5 * v.z * k[1][3]);
    v = {ax * r * v.x, ay * r * v.y, az * r * v.z + az * 1.4};
  }
  return m;
}

/// A block with draft: an irregular convex pentagon of about `size_mm`
/// extruded to `height_mm`, each wall leaning inward by its own angle
/// (`min_draft_deg` to `max_draft_deg`, from `seed`). Walls meshed in cells
/// of at most `cell_mm`.
inline TriangleMesh make_drafted_block(unsigned seed, double size_mm = 50, double height_mm = 30, double cell_mm = 0.5,
                                       double min_draft_deg = 3, double max_draft_deg = 12) {
  std::mt19937 random(seed);
  std::uniform_real_distribution<double> u(0, 1);
  constexpr int n = 5;
  std::array<Point3, n> base;
  for (int i = 0; i < n; ++i) {
    const double angle = 2 * std::numbers::pi * (i + 0.35 * (u(random) - 0.5)) / n;
    const double radius = 0.5 * size_mm * (0.8 + 0.35 * u(random));
    base[static_cast<std::size_t>(i)] = {radius * std::cos(angle), radius * std::sin(angle), 0};
  }
  std::array<double, n> draft;
  for (double& d : draft) d = (min_draft_deg + (max_draft_deg - min_draft_deg) * u(random)) * std::numbers::pi / 180;
  // Edge i runs base[i] -> base[i+1]; its inward normal in plan.
  auto inward = [&](int i) {
    const Point3 a = base[static_cast<std::size_t>(i)], b = base[static_cast<std::size_t>((i + 1) % n)];
    const Point3 e = unit3(b - a);
    return Point3{-e.y, e.x, 0};
  };
  // The corner between edges i-1 and i at height z: both edge lines moved in by z tan(draft).
  auto corner = [&](int i, double z) {
    const int prev = (i + n - 1) % n;
    const Point3 n1 = inward(prev), n2 = inward(i);
    const double d1 = z * std::tan(draft[static_cast<std::size_t>(prev)]), d2 = z * std::tan(draft[static_cast<std::size_t>(i)]);
    const Point3 p = base[static_cast<std::size_t>(i)];
    // Solve n1.(x - p) = d1, n2.(x - p) = d2 in plan.
    const double det = n1.x * n2.y - n1.y * n2.x;
    const double x = (d1 * n2.y - d2 * n1.y) / det, y = (n1.x * d2 - n2.x * d1) / det;
    return Point3{p.x + x, p.y + y, z};
  };
  std::array<int, n> cells;
  int ring = 0;
  for (int i = 0; i < n; ++i) {
    const double len = norm3(base[static_cast<std::size_t>((i + 1) % n)] - base[static_cast<std::size_t>(i)]);
    cells[static_cast<std::size_t>(i)] = std::max(1, static_cast<int>(std::ceil(len / cell_mm)));
    ring += cells[static_cast<std::size_t>(i)];
  }
  const int rows = std::max(1, static_cast<int>(std::ceil(height_mm / cell_mm)));
  TriangleMesh m;
  for (int j = 0; j <= rows; ++j) {
    const double z = height_mm * j / rows;
    for (int i = 0; i < n; ++i) {
      const Point3 a = corner(i, z), b = corner((i + 1) % n, z);
      for (int k = 0; k < cells[static_cast<std::size_t>(i)]; ++k)
        m.vertices.push_back(a + (static_cast<double>(k) / cells[static_cast<std::size_t>(i)]) * (b - a));
    }
  }
  auto at = [&](int j, int k) { return static_cast<std::uint32_t>(j * ring + (k % ring)); };
  for (int j = 0; j < rows; ++j)
    for (int k = 0; k < ring; ++k) {
      // CCW seen from outside: the ring runs CCW seen from above.
      m.triangles.push_back({at(j, k), at(j, k + 1), at(j + 1, k + 1)});
      m.triangles.push_back({at(j, k), at(j + 1, k + 1), at(j + 1, k)});
    }
  Point3 bottom{0, 0, 0}, top{0, 0, 0};
  for (int k = 0; k < ring; ++k) {
    bottom = bottom + m.vertices[at(0, k)];
    top = top + m.vertices[at(rows, k)];
  }
  const auto b = static_cast<std::uint32_t>(m.vertices.size());
  m.vertices.push_back((1.0 / ring) * bottom);
  const auto t = static_cast<std::uint32_t>(m.vertices.size());
  m.vertices.push_back((1.0 / ring) * top);
  for (int k = 0; k < ring; ++k) {
    m.triangles.push_back({b, at(0, k + 1), at(0, k)});
    m.triangles.push_back({t, at(rows, k), at(rows, k + 1)});
  }
  return m;
}

/// One of CGAL's meshes, scaled so its largest extent is `size_mm`, resting on z = 0.
inline TriangleMesh load_cgal_part(const std::string& name, double size_mm, int subdivisions) {
  TriangleMesh m = read_mesh_file(std::filesystem::path(LAMINA_CGAL_MESHES) / (name + ".off"));
  Box3 box;
  for (const auto& v : m.vertices) box.add(v);
  const double scale = size_mm / std::max({box.max.x - box.min.x, box.max.y - box.min.y, box.max.z - box.min.z});
  for (auto& v : m.vertices) v = {scale * (v.x - box.min.x), scale * (v.y - box.min.y), scale * (v.z - box.min.z)};
  for (int i = 0; i < subdivisions; ++i) m = subdivide(m);
  return m;
}

/// Area-weighted vertex normals (outward for an outward mesh).
inline std::vector<Point3> vertex_normals(const TriangleMesh& m) {
  std::vector<Point3> n(m.vertices.size(), {0, 0, 0});
  for (const auto& t : m.triangles) {
    const Point3 f = cross3(m.vertices[t[1]] - m.vertices[t[0]], m.vertices[t[2]] - m.vertices[t[0]]);
    for (std::uint32_t i : t) n[i] = n[i] + f;
  }
  for (auto& v : n) v = norm3(v) > 0 ? unit3(v) : Point3{0, 0, 1};
  return n;
}

/// The bump profile: 1 at the centre, 0 at `radius` and beyond (cos^2).
inline double bump_profile(double distance, double radius) {
  if (distance >= radius) return 0;
  const double c = std::cos(0.5 * std::numbers::pi * distance / radius);
  return c * c;
}

struct Bump {
  Point3 centre;      ///< on the surface
  Point3 direction;   ///< outward normal there
  double height_mm = 0.5;
  double radius_mm = 5;
};

/// The mesh with every vertex near the bump moved along the bump's direction.
inline TriangleMesh add_bump(TriangleMesh m, const Bump& bump) {
  for (auto& v : m.vertices)
    v = v + (bump.height_mm * bump_profile(norm3(v - bump.centre), bump.radius_mm)) * bump.direction;
  return m;
}

/// A place for a bump: a vertex away from the top and bottom whose normal
/// points near `azimuth_rad` in plan, where the surface is smooth across the
/// bump (every normal within its radius + 1 mm turns least from the
/// centre's): a bump over a corner would lean on two faces.
inline Bump bump_site(const TriangleMesh& m, double azimuth_rad) {
  Box3 box;
  for (const auto& v : m.vertices) box.add(v);
  const auto normals = vertex_normals(m);
  const Point3 want{std::cos(azimuth_rad), std::sin(azimuth_rad), 0};
  const double mid = 0.5 * (box.min.z + box.max.z), half = 0.5 * (box.max.z - box.min.z);
  std::vector<std::size_t> candidates;
  for (std::size_t i = 0; i < m.vertices.size(); ++i)
    if (dot3(normals[i], want) > 0.7 && std::abs(m.vertices[i].z - mid) < 0.5 * half) candidates.push_back(i);
  if (candidates.empty())
    for (std::size_t i = 0; i < m.vertices.size(); ++i) candidates.push_back(i);
  const std::size_t stride = std::max<std::size_t>(1, candidates.size() / 150);
  const Bump shape{};
  std::size_t best = candidates.front();
  double best_flatness = -2;
  for (std::size_t k = 0; k < candidates.size(); k += stride) {
    const std::size_t c = candidates[k];
    double flatness = 1;  // the smallest cosine between the centre's normal and one near it
    for (std::size_t i = 0; i < m.vertices.size() && flatness > best_flatness; ++i)
      if (norm3(m.vertices[i] - m.vertices[c]) < shape.radius_mm + 1) flatness = std::min(flatness, dot3(normals[i], normals[c]));
    if (flatness > best_flatness) best_flatness = flatness, best = c;
  }
  return {m.vertices[best], normals[best], shape.height_mm, shape.radius_mm};
}

inline TriangleMesh transformed(TriangleMesh m, const RigidTransform& t) {
  for (auto& v : m.vertices) v = t.apply(v);
  return m;
}

/// A rigid motion of `shift_mm` in a random direction and `tilt_deg` about a
/// random axis through `centre`.
inline RigidTransform random_motion(std::mt19937& random, const Point3& centre, double shift_mm, double tilt_deg) {
  std::normal_distribution<double> g(0, 1);
  const Point3 axis = unit3({g(random), g(random), g(random)});
  const Point3 direction = unit3({g(random), g(random), g(random)});
  return RigidTransform::translation(shift_mm * direction) *
         RigidTransform::rotation(axis, tilt_deg * std::numbers::pi / 180, centre);
}

/// What a probe with a ball of radius 0 would report: the sections of the
/// part by the levels z_min, z_min + spacing, ... below z_max, resampled every
/// `point_spacing_mm` along each contour, each point moved by Gaussian noise
/// of `noise_mm` (one sigma per axis).
inline std::vector<InspectionLevel> scan_levels(const TriangleMesh& part, double z_min, double z_max, double spacing_mm,
                                                double point_spacing_mm, double noise_mm, std::mt19937& random) {
  std::vector<double> zs;
  for (double z = z_min; z < z_max; z += spacing_mm) zs.push_back(z);
  const Slices slices = slice_mesh(part, zs);
  std::normal_distribution<double> g(0, noise_mm);
  std::vector<InspectionLevel> levels;
  for (const auto& level : slices.contours.levels) {
    InspectionLevel out{level.z, {}};
    for (const auto& contour : level.contours) {
      const auto& p = contour.points;
      double carry = 0;
      for (std::size_t i = 0; i < p.size(); ++i) {
        const Point2 a = p[i], b = p[(i + 1) % p.size()];
        const double len = std::hypot(b.x - a.x, b.y - a.y);
        double s = carry;
        for (; s < len; s += point_spacing_mm) {
          const double f = s / len;
          const Point3 q{a.x + f * (b.x - a.x), a.y + f * (b.y - a.y), level.z};
          out.points.push_back({noise_mm > 0 ? Point3{q.x + g(random), q.y + g(random), q.z + g(random)} : q, 0});
        }
        carry = s - len;
      }
    }
    if (!out.points.empty()) levels.push_back(std::move(out));
  }
  return levels;
}

}  // namespace lamina::reconstruct::test
