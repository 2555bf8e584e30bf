#pragma once
// The inspection while a scan runs, level by level. A level's hits get their
// deviations at once, under the alignment as it stands; with best-fit, each
// level then moves the alignment by one ICP step over its own hits and an
// even sample of the earlier ones (so a level costs the same at level 1,000
// as at level 10). When the whole inspection is asked for, the levels whose
// deviations were computed under an alignment that has since moved (by more
// than `drift_mm` anywhere on the nominal) are computed again; at the end of
// the scan, settle() runs the full fit to convergence.
//
// Thread-safe: one writer (add_level and settle, from one thread at a time:
// the scan) and any number of readers. Readers compute outside the lock; the
// writer waits only for copies of pointers.

#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <random>
#include <vector>

#include "reconstruct/inspect.hpp"

namespace lamina::reconstruct {

struct InspectorOptions {
  Tolerance tolerance;
  Alignment alignment = Alignment::none;
  RigidTransform placement;               ///< scan to nominal before any fit (identity: the nominal is placed)
  double coverage_radius_mm = 2.0;        ///< coverage.hpp
  std::size_t fit_sample = 1000;          ///< earlier hits re-fitted with each level
  double drift_mm = 0.0005;               ///< a level is recomputed when the alignment moved more than this
  FitOptions fit;                         ///< of settle()
};

class Inspector {
 public:
  /// Throws InspectionError for a bad tolerance.
  Inspector(std::shared_ptr<const Nominal> nominal, InspectorOptions options);

  /// A level's probe points (replacing an earlier level at the same z):
  /// their deviations, then one best-fit step. Throws InspectionError when
  /// the first points do not overlap the nominal (check_overlap).
  DeviationStats add_level(double z, std::vector<ProbePoint> points);
  /// The full fit over every point, to convergence (best-fit; else nothing).
  void settle();

  /// The whole inspection now (stale levels recomputed, coverage measured).
  Inspection inspection() const;
  /// Deviations of other points (the skin's vertices) under the current alignment.
  std::vector<double> deviations_of(const std::vector<Point3>& points) const;

  RigidTransform transform() const;
  /// Grows with every add_level and settle.
  std::uint64_t revision() const;
  std::size_t levels() const;
  const Nominal& nominal() const noexcept { return *nominal_; }
  const InspectorOptions& options() const noexcept { return options_; }

 private:
  struct Level {
    std::shared_ptr<const std::vector<ProbePoint>> points;
    std::shared_ptr<const std::vector<PointDeviation>> deviations;
    RigidTransform computed_under;
    DeviationStats stats;
  };
  std::shared_ptr<const Nominal> nominal_;
  InspectorOptions options_;
  mutable std::mutex mutex_;
  mutable std::map<double, Level> levels_;  ///< by z; readers store the levels they recomputed
  int steps_ = 0;                        ///< fit steps so far
  RigidTransform transform_;
  FitResult fit_;
  bool settled_ = false;
  std::uint64_t revision_ = 0;
  // The writer's alone:
  std::size_t seen_ = 0;                 ///< points offered to the sample so far
  std::vector<ProbePoint> sample_;       ///< reservoir of earlier points for the live fit
  std::vector<ClosestPoint> sample_hints_;  ///< one per sample point
  std::mt19937_64 random_{20240521};
};

}  // namespace lamina::reconstruct
