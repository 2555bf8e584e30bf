#pragma once
// The CAD nominal of an inspection: a triangle mesh with CGAL's AABB tree for
// closest points, and the signed distance of a point to it (positive outside
// the material). Where the closest point lies on an edge or a vertex, the side
// comes from the angle-weighted pseudo-normal of that feature (Baerentzen and
// Aanaes, 2005), which gives the right sign for any point near a closed mesh.
//
// Built once, immutable; const queries are safe from several threads.

#include <array>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "reconstruct/inspection.hpp"
#include "reconstruct/mesh.hpp"

namespace lamina::reconstruct {

/// The nominal's point nearest a query.
struct ClosestPoint {
  Point3 point;                  ///< on the nominal, mm
  Point3 normal;                 ///< unit, outward: the pseudo-normal of the face, edge or vertex it lies on
  double signed_distance = 0;    ///< from the query, mm; positive outside
  std::uint32_t triangle = 0;    ///< index into mesh().triangles
};

/// What building a nominal did to its mesh, for the report and the log.
struct NominalReport {
  std::size_t input_vertices = 0, input_triangles = 0;
  std::size_t vertices = 0, triangles = 0;
  bool closed = false;           ///< bounds a volume (no border edge)
  bool reoriented = false;       ///< faces were flipped to point out of the material
  double area_mm2 = 0;
  std::vector<std::string> notes;  ///< one sentence per repair
};

class Nominal {
 public:
  /// Repairs the soup (merges duplicate points, drops degenerate and
  /// duplicate faces), orients it outward and builds the tree. Throws
  /// InspectionError when nothing with an area is left.
  explicit Nominal(const TriangleMesh& mesh, std::string source = "nominal");
  ~Nominal();
  Nominal(Nominal&&) noexcept;
  Nominal& operator=(Nominal&&) noexcept;

  /// Reads an STL, PLY, OFF or OBJ file (reconstruct/mesh_io.hpp) and builds
  /// the nominal; InspectionError names the file and the problem.
  static Nominal load(const std::filesystem::path& path);

  const TriangleMesh& mesh() const noexcept;
  const NominalReport& report() const noexcept;
  const Box3& bounds() const noexcept;

  ClosestPoint closest(const Point3& p) const;
  /// The same, starting from a point and triangle near the answer (an earlier
  /// answer for a nearby query): much faster when the hint is good.
  ClosestPoint closest(const Point3& p, const ClosestPoint& hint) const;

  /// Area-weighted centroid of the surface and its second moments about it
  /// (row-major 3x3, per unit area): the principal axes of the nominal.
  Point3 surface_centroid() const noexcept;
  std::array<double, 9> surface_covariance() const noexcept;

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

/// The mesh moved so that its bounding-box bottom centre lies at `place`
/// (DESIGN.md section 4.7, [inspect] place, as [sim] place).
TriangleMesh place_mesh(TriangleMesh mesh, const Point3& place);

}  // namespace lamina::reconstruct
