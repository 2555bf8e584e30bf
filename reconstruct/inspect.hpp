#pragma once
// One inspection of a scan against its nominal (DESIGN.md section 4.9): the
// alignment (none, or best fit), each point's signed deviation, statistics
// per level and overall, and the parts of the nominal no point reached. What
// `lamina-inspect` computes offline, and what the daemon's live inspection
// (inspector.hpp) settles on when asked.

#include <string>
#include <vector>

#include "reconstruct/best_fit.hpp"
#include "reconstruct/coverage.hpp"
#include "reconstruct/inspection.hpp"
#include "reconstruct/mesh.hpp"
#include "reconstruct/nominal.hpp"

namespace lamina::reconstruct {

/// What is inspected: the levels' probe points, and points on no level (the
/// vertices of a mesh that was not scanned in levels).
struct InspectionInput {
  std::vector<InspectionLevel> levels;   ///< increasing z
  std::vector<ProbePoint> other;
};

/// A mesh's vertices as surface points, grouped into levels by their exact z
/// (a Lamina skin's vertices lie on its levels; a z held by fewer than three
/// vertices is no level, and those vertices go to `other`).
InspectionInput probe_points_of_mesh(const TriangleMesh& mesh);

struct InspectOptions {
  Tolerance tolerance;
  Alignment alignment = Alignment::none;
  FitStart start = FitStart::automatic;  ///< best-fit only
  FitOptions fit;
  /// The nominal's placement relative to the scan: the transform for `none`,
  /// the first start for best-fit. Identity: the nominal is where the scan is.
  RigidTransform placement;
  /// A nominal patch is measured when a point lies this close (coverage.hpp);
  /// 0: the larger of the median level spacing and the median distance
  /// between consecutive points of a level.
  double coverage_radius_mm = 0;
};

struct LevelInspection {
  double z = 0;
  DeviationStats stats;
  std::vector<PointDeviation> points;   ///< in the order given
};

struct Inspection {
  Alignment alignment = Alignment::none;
  RigidTransform transform;             ///< applied to the scan to align it with the nominal
  FitResult fit;                        ///< for none: iterations 0, rms of the deviations
  Tolerance tolerance;
  DeviationStats overall;               ///< every point, levels and others
  std::vector<LevelInspection> levels;
  std::vector<PointDeviation> other;
  Coverage coverage;
  std::vector<std::string> warnings;
};

/// The signed deviation of each point under `transform` (scan to nominal),
/// with the surface point it stands for. `hints`, when of the same size,
/// start the closest-point searches (and are updated).
std::vector<PointDeviation> deviations(const Nominal& nominal, const std::vector<ProbePoint>& points,
                                       const RigidTransform& transform, std::vector<ClosestPoint>* hints = nullptr);

/// The coverage radius InspectOptions uses when it is 0.
double default_coverage_radius(const InspectionInput& input);

/// Throws InspectionError when the scan's points (under the placement) and
/// the nominal do not overlap, or when there are no points.
void check_overlap(const Nominal& nominal, const InspectionInput& input, const RigidTransform& placement);

/// Aligns (when asked), then measures. Throws InspectionError on bad input
/// (no points, no overlap, a bad tolerance).
Inspection inspect(const Nominal& nominal, const InspectionInput& input, const InspectOptions& options);

/// Deviations and statistics under a given transform (no fitting): the part
/// of inspect() after the alignment.
Inspection measure(const Nominal& nominal, const InspectionInput& input, const RigidTransform& transform,
                   const Tolerance& tolerance, double coverage_radius_mm);

}  // namespace lamina::reconstruct
