#pragma once
// Inspection against a CAD nominal (DESIGN.md section 4.9): the value types
// every part of it shares. The pieces, one per file:
//
//   nominal.hpp     the nominal mesh, CGAL's AABB tree, signed distance
//   best_fit.hpp    ICP alignment of the scan to the nominal (point to plane, Eigen)
//   coverage.hpp    the parts of the nominal no hit reached
//   inspect.hpp     deviations and statistics per level and overall
//   inspector.hpp   the same, level by level while a scan runs
//   inspection_output.hpp   colour map, coloured PLY, inspection.csv, report JSON
//
// Deviation is signed: positive where the scanned surface lies outside the
// nominal (excess material), negative inside. A probe point is a stylus ball
// centre with its radius (a hit) or a surface point (radius 0, a mesh
// vertex); its deviation is that of the surface point the ball touched,
// compensated along the nominal's normal: signed distance of the centre minus
// the radius.

#include <array>
#include <cstddef>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "reconstruct/geometry.hpp"

namespace lamina::reconstruct {

/// Bad inspection input (an unreadable or empty nominal, a nominal that does
/// not overlap the scan, a bad tolerance): the message says what and where.
class InspectionError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// A rigid motion p -> R p + t, stored as the 4x4 row-major matrix the report
/// shows (rows [R | t], then 0 0 0 1).
struct RigidTransform {
  std::array<double, 16> m{1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};

  static RigidTransform translation(const Point3& t) noexcept;
  /// A rotation by `angle_rad` about the unit `axis` through `centre`.
  static RigidTransform rotation(const Point3& axis, double angle_rad, const Point3& centre = {}) noexcept;

  Point3 apply(const Point3& p) const noexcept;
  /// The linear part only (for directions).
  Point3 rotate(const Point3& v) const noexcept;
  RigidTransform inverse() const noexcept;
  /// `a * b` applies b first, then a.
  friend RigidTransform operator*(const RigidTransform& a, const RigidTransform& b) noexcept;

  Point3 offset() const noexcept { return {m[3], m[7], m[11]}; }
  /// Angle of the rotation part, rad, in [0, pi].
  double rotation_angle() const noexcept;
  /// Largest distance a point of the box [lo, hi] moves under this motion (an upper bound), mm.
  double displacement_bound(const Point3& lo, const Point3& hi) const noexcept;
};

/// Tolerance band of the deviation, mm: lower < upper.
struct Tolerance {
  double lower = -0.1;
  double upper = 0.1;
};

/// Throws InspectionError unless lower < upper, both finite.
void check_tolerance(const Tolerance& tolerance);

enum class Alignment { none, best_fit };
/// "none", "best-fit".
std::string_view to_string(Alignment alignment) noexcept;
/// The alignment a name gives ("none", "best-fit"); nullopt otherwise.
std::optional<Alignment> alignment_from_name(std::string_view name) noexcept;

/// A hit (stylus ball centre and its radius) or a surface point (radius 0).
struct ProbePoint {
  Point3 position;      ///< mm, scan (machine) coordinates
  double radius = 0;    ///< stylus ball radius, mm
};

/// The probe points of one level.
struct InspectionLevel {
  double z = 0;                      ///< level coordinate
  std::vector<ProbePoint> points;
};

/// One point's result.
struct PointDeviation {
  Point3 surface;       ///< the touched surface point, scan coordinates, mm
  double deviation = 0; ///< signed, mm
};

/// Statistics of a set of deviations, mm. All zero when count is 0.
struct DeviationStats {
  std::size_t count = 0;
  double min = 0, max = 0, mean = 0;
  double sigma = 0;                ///< standard deviation about the mean
  double rms = 0;                  ///< root mean square (about zero)
  double within_tolerance = 0;     ///< fraction of the points with lower <= deviation <= upper
};

DeviationStats deviation_stats(const std::vector<double>& deviations, const Tolerance& tolerance);

/// Box of a set of points, mm.
struct Box3 {
  Point3 min, max;
  bool empty = true;
  void add(const Point3& p) noexcept;
  /// True when the boxes, each grown by `margin`, share a point.
  bool overlaps(const Box3& other, double margin = 0) const noexcept;
  double diagonal() const noexcept;
};

}  // namespace lamina::reconstruct
