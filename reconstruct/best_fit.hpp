#pragma once
// Best-fit alignment of a scan to its nominal: the rigid motion that
// minimises the point-to-plane distance of the probe points to the nominal
// (ICP: closest points from the nominal's AABB tree, then a Gauss-Newton step
// of the linearised motion solved with Eigen, repeated until it stops moving).
//
// - Robust: each step weights the residuals with Tukey's biweight at 4.685
//   times their scale (1.4826 times their median absolute deviation), so a
//   real defect of the part (a bump, a missing chamfer) is shown by the
//   inspection, not fitted away. Before the fit settles the scale is large
//   and every point counts.
// - Directions the points do not pin down (the turn of a cylinder about its
//   axis, the height of a prism scanned only on its walls, the tilts of a
//   single level) are left where the start put them: the step is solved in
//   the eigenbasis of the 6x6 normal matrix, without its near-null
//   directions. "Near" is relative: the facets of a tessellated cylinder pin
//   its turn only through their sagitta, a ten-thousandth of what its walls
//   pin, and that is not a fit.
// - Starts: the placement (the transform given, identity when the nominal is
//   where the scan is), or the centroid and principal axes of the points
//   matched to the nominal's surface ones (four right-handed sign choices),
//   or both, keeping the best.

#include <cstddef>
#include <string_view>
#include <vector>

#include "reconstruct/inspection.hpp"
#include "reconstruct/nominal.hpp"

namespace lamina::reconstruct {

enum class FitStart {
  placement,        ///< from the transform given
  principal_axes,   ///< from the centroid and principal axes
  automatic,        ///< both; the placement unless another start fits clearly better
};
/// "placement", "principal-axes", "auto".
std::string_view to_string(FitStart start) noexcept;

struct FitOptions {
  int max_iterations = 60;
  double rotation_tolerance_rad = 1e-8;  ///< a step smaller than both tolerances has converged
  double translation_tolerance_mm = 1e-6;
  bool robust = true;                    ///< Tukey's biweight (above); false: plain least squares
  std::size_t max_points = 50000;        ///< a larger scan is fitted on an even subsample of this many
  /// Relative size below which an eigenvalue of the normal matrix is a
  /// direction the points do not constrain (the walls of a prism with a 1
  /// degree draft pin its height at 3e-4; a 720-facet cylinder's turn, 6e-6).
  double degenerate_ratio = 1e-4;
  /// Residuals once more after the last step, for rms and inliers; false:
  /// those the last step started from (one query per point less).
  bool final_evaluation = true;
  /// The first this many hints are the points' closest points under the
  /// start itself (found by the caller): the first step uses them as they are.
  std::size_t exact_hints = 0;
};

struct FitResult {
  RigidTransform transform;      ///< applied to the scan, aligns it with the nominal
  double rms_mm = 0;             ///< of all fitted points' point-to-plane residuals after the fit
  double inlier_rms_mm = 0;      ///< of the points the robust weights kept
  double inliers = 1;            ///< fraction of points with a non-zero weight in the last step
  int iterations = 0;            ///< Gauss-Newton steps taken
  bool converged = false;        ///< the last step was below the tolerances
  int constrained = 0;           ///< directions of the motion the points pin down (6: all)
  FitStart start = FitStart::placement;  ///< where the kept fit started
};

/// ICP from `start`. Throws InspectionError for an empty point set.
/// `hints`, when given, holds one closest point per point from an earlier
/// call (or is empty and gets filled): later calls start their searches there.
FitResult fit_to_nominal(const Nominal& nominal, const std::vector<ProbePoint>& points, const RigidTransform& start,
                         const FitOptions& options = {}, std::vector<ClosestPoint>* hints = nullptr);

/// fit_to_nominal from the placement, the principal axes, or both.
FitResult best_fit(const Nominal& nominal, const std::vector<ProbePoint>& points, const RigidTransform& placement,
                   FitStart start = FitStart::automatic, const FitOptions& options = {});

/// The four right-handed starts that map the points' centroid and principal
/// axes onto the nominal's surface ones (largest axis onto largest).
std::vector<RigidTransform> principal_axes_starts(const Nominal& nominal, const std::vector<ProbePoint>& points);

}  // namespace lamina::reconstruct
