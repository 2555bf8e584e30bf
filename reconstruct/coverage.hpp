#pragma once
// The parts of the nominal no hit reached. The nominal's surface is cut into
// patches about half the coverage radius across; a patch is measured when a
// surface point of the scan (aligned to the nominal) lies within the radius
// of its centre. The unmeasured patches are joined into regions where they
// touch, each with its area and where it is.
//
// A scan in levels sees the surface between two levels only through them, so
// the radius is about one level spacing: a face wider than that which no
// level crosses (the top of a box, the floor of a pocket) is not measured.

#include <cstddef>
#include <vector>

#include "reconstruct/inspection.hpp"
#include "reconstruct/nominal.hpp"

namespace lamina::reconstruct {

struct NotMeasuredRegion {
  double area_mm2 = 0;
  Point3 centroid;        ///< area-weighted, nominal coordinates, mm
  Point3 normal;          ///< mean outward normal (unit): which way the region faces
  Box3 box;               ///< of its patches' centres
};

struct Coverage {
  double radius_mm = 0;             ///< the distance within which a hit measures the nominal
  double nominal_area_mm2 = 0;
  double not_measured_area_mm2 = 0;
  std::vector<NotMeasuredRegion> regions;  ///< largest first
};

/// `surface_points` in the nominal's coordinates (after alignment). At most
/// about `max_patches` patches are made (larger patches on a large nominal).
/// Throws InspectionError for a radius that is not positive.
Coverage measure_coverage(const Nominal& nominal, const std::vector<Point3>& surface_points, double radius_mm,
                          std::size_t max_patches = 400000);

}  // namespace lamina::reconstruct
