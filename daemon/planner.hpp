#pragma once
// The planner: which levels to probe, and where to probe on each level.
//
//  - LevelPlan: levels from a range and a spacing (or a count) along the sweep
//    normal, refinement levels inserted midway up to a depth, and the check
//    that refuses a plan reaching outside the work envelope.
//  - The table walks (daemon/level_walk.hpp, daemon/survey.hpp) speak the
//    Step protocol below: a walk proposes a step (legs of travel, guarded
//    unless known free, then a measuring probe), the session runs it and
//    reports what it gave.
//  - RadialSweep (tables, star-shaped parts): rays from the region's border
//    toward a centre, the first crossing of each ray.
//  - TraceCoverage (arms): ask for a level, check the traced hits' coverage,
//    ask again where it is thin.
//
// Every move a strategy proposes lies inside the envelope: probe segments are
// clipped to it, and a move that cannot be is skipped, never sent.

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "daemon/config.hpp"
#include "daemon/level_assembly.hpp"
#include "daemon/plane_frame.hpp"
#include "drivers/envelope.hpp"
#include "drivers/result.hpp"

namespace lamina::daemon {

using reconstruct::Point2;

struct PlannedLevel {
  std::uint32_t id = 0;         ///< stable id (journal records use it)
  double z = 0;                 ///< level coordinate along the normal, mm
  int depth = 0;                ///< 0: configured; k: k-th midway insertion
  friend bool operator==(const PlannedLevel&, const PlannedLevel&) = default;
};

/// Level coordinates for [z_min, z_max] by spacing (z_min + k * spacing while
/// <= z_max) or by count (evenly, both ends included).
std::vector<double> level_positions(double z_min, double z_max, std::optional<double> spacing,
                                    std::optional<int> count);

/// The levels of a scan, kept sorted by z.
class LevelPlan {
public:
  /// Builds the configured levels; an error (outside_envelope) when a level,
  /// the search region on it, or the clearance height reaches outside the envelope.
  static drivers::Result<LevelPlan> make(const Config& config);

  const std::vector<PlannedLevel>& levels() const noexcept { return levels_; }
  const PlaneFrame& frame() const noexcept { return frame_; }
  /// Inserts a level midway between the levels `below` and `above` (ids)
  /// unless that would exceed max_refine_depth or the two are not neighbours.
  std::optional<PlannedLevel> refine(std::uint32_t below, std::uint32_t above);
  const PlannedLevel* find(std::uint32_t id) const noexcept;

private:
  std::vector<PlannedLevel> levels_;
  PlaneFrame frame_;
  int max_refine_depth_ = 0;
  std::uint32_t next_id_ = 0;
};

/// One leg of travel in a walk's step.
struct Leg {
  enum class Kind : std::uint8_t {
    /// A probe move at the travel feed that stops on contact (the probe
    /// watches it): for a path nothing says is free.
    guarded,
    /// A plain move, for a path the walk knows is free (back along a line
    /// the stylus swept, down a column it came up).
    plain,
    /// Up to clearance height by whatever way is free: straight up, guarded,
    /// else back along the stylus's trail until up is free (`to` is ignored).
    escape,
  };
  Vec3 to;                      ///< machine mm
  Kind kind = Kind::guarded;
  /// Guarded: after a contact, the stylus goes back along the leg this far
  /// (mm, at most to the leg's start; 0: to the start).
  double backoff = 0;
};

/// One step of a walk: travel, then (when `probe` is set) a measuring probe
/// move at the touch feed from where the travel ends toward `probe`.
struct Step {
  std::vector<Leg> travel;
  std::optional<Vec3> probe;
  Point2 direction;             ///< in-plane unit direction of the probe (toward the material)
  /// The distance from the probe's start to where the walk predicts the
  /// surface, mm; the floor counts probe.approach for each touch, so what a
  /// shorter one saves is measured (0: no prediction).
  double approach = 0;
  /// What the step is for, for the report's account of machine time per
  /// level ("follow", "seek", "search", "holes", "survey", "radial").
  const char* purpose = "";
};

/// What a step gave.
struct StepReport {
  enum class Kind {
    done,     ///< every leg ran (a step without a probe)
    blocked,  ///< a guarded leg met the part at `contact` and backed off
    touched,  ///< the probe touched at `contact` (ball centre); the stylus backed off
    missed,   ///< the probe reached its target without touching
    refused,  ///< the machine refused a leg or the probe (counted; never on a good scan)
  };
  Kind kind = Kind::done;
  std::size_t leg = 0;          ///< blocked, refused: the leg (travel.size() for the probe)
  Vec3 contact;
  Vec3 at;                      ///< where the stylus stands now, free
};

/// Clips the segment a->b to the envelope (b moves); false when a is outside.
bool clip_to_envelope(const drivers::Envelope& envelope, const Vec3& a, Vec3& b);

/// The geometry and machine limits every strategy works with.
struct WalkOptions {
  PlaneFrame frame;
  drivers::Envelope envelope{{0, 0, 0}, {300, 300, 200}};
  double region_min[2] = {0, 0}, region_max[2] = {300, 300};
  double clearance_z = 150;     ///< machine z of moves between contours
  double point_spacing = 2;
  double approach = 5, search = 5, retract = 2;
  double stylus_radius = 1;
  double min_feature = 6;       ///< section pieces this wide are found wherever they are in the region
  double level_spacing = 2;     ///< planned distance between levels, mm (the survey's height pitch follows it)
  bool curvature_spacing = false;
  static WalkOptions from(const Config& config, const PlaneFrame& frame);
};

/// Radial sweep on one level: rays from the border of the region toward its
/// centre (or `centre`), one hit per ray. Every move between rays is
/// guarded; each ray starts from the border, where the part is not.
class RadialSweep {
public:
  /// `at`: where the stylus stands when the level begins.
  RadialSweep(double z, WalkOptions options, Vec3 at, std::optional<Point2> centre = std::nullopt);
  std::optional<Step> next();
  bool report(const StepReport& outcome);  ///< true: the touch is a hit of the level
  const std::vector<LevelHit>& hits() const noexcept { return hits_; }

private:
  double z_;
  WalkOptions o_;
  Point2 centre_;
  double radius_;
  std::size_t rays_, next_ray_ = 0;
  Vec3 at_;
  Vec3 last_start_;             ///< where the last ray began, on the border
  bool swept_ = false;          ///< the last ray's probe ran from last_start_ (a touch or a miss)
  Point2 last_dir_{};
  std::vector<LevelHit> hits_;
};

/// Arms: is a traced level covered well enough? Returns the thin spans:
/// pairs of consecutive contour points further apart than gap_factor *
/// point_spacing, and an empty level reports one span (the whole level).
struct ThinSpan {
  Point2 from, to;
  double length = 0;
};
std::vector<ThinSpan> trace_coverage(const AssembledLevel& level, double point_spacing, double gap_factor);

/// The arm's conversation for one level: ask, check, ask again where thin.
class TraceCoverage {
public:
  TraceCoverage(double z, double point_spacing, double gap_factor, int max_requests = 3);
  /// What to ask the operator now; nullopt when the level is accepted.
  struct Request {
    double z = 0;
    std::vector<ThinSpan> thin;  ///< empty on the first request: trace it all
    int attempt = 1;
  };
  std::optional<Request> next() const;
  /// The level as assembled from everything traced so far.
  void traced(const AssembledLevel& level);
  bool accepted() const noexcept { return accepted_; }

private:
  double z_, point_spacing_, gap_factor_;
  int max_requests_, requests_ = 0;
  bool accepted_ = false;
  std::vector<ThinSpan> thin_;
};

}  // namespace lamina::daemon
