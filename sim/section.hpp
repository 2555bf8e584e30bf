#pragma once
// The section of a part by a level plane z = c: its contours as closed
// polylines (CGAL Polygon_mesh_slicer). The arm's simulated operator traces
// these; tests compare them with a scan.

#include <memory>
#include <vector>

#include "drivers/device.hpp"

namespace lamina::sim {

class Part;

/// One curve of a section, in machine coordinates (z = the level).
struct SectionCurve {
  std::vector<drivers::Vec3> points;  ///< for a closed curve the first point is not repeated at the end
  bool closed = true;                 ///< false only for an open part cut across a border
};

/// Slices one part at any number of levels; keeps CGAL's slicer (and its
/// AABB tree) between calls. Not thread-safe.
class PartSlicer {
public:
  explicit PartSlicer(const Part& part);
  ~PartSlicer();
  PartSlicer(const PartSlicer&) = delete;
  PartSlicer& operator=(const PartSlicer&) = delete;

  /// The curves of the section at z = level_mm (none when the plane misses the part).
  std::vector<SectionCurve> at(double level_mm) const;

private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// One-off section of `part` at z = level_mm.
std::vector<SectionCurve> section(const Part& part, double level_mm);

/// Enclosed area of a closed curve, projected on the xy plane (absolute value), mm^2.
double curve_area(const SectionCurve& curve) noexcept;
/// Length of the curve (closing segment included when closed), mm.
double curve_length(const SectionCurve& curve) noexcept;

}  // namespace lamina::sim
