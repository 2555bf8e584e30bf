#pragma once
// The planner: which levels to probe, and where to probe on each level.
//
//  - LevelPlan: levels from a range and a spacing (or a count) along the sweep
//    normal, refinement levels inserted midway up to a depth, and the check
//    that refuses a plan reaching outside the work envelope.
//  - ContourFollower (tables): a pure state machine. next() proposes a probe
//    move, report() takes its outcome. It seeds touches from outside the
//    part's footprint (the search region's border), then steps along each
//    contour by point_spacing, approaching along the in-plane normal predicted
//    from the last hits, until the contour closes. Contours the border cannot
//    reach (a hole open from above) are seeded from the level below, and
//    from above: a guarded descent at the centroid of each closed contour,
//    then a probe out toward it. It
//    stays at the level's height while on a contour (the approach leg of
//    each probe is guarded, so a concave corner blocks instead of colliding),
//    leaves a contour back along its seed line, and rises to clearance only
//    where that line started.
//  - RadialSweep (tables, star-shaped parts): rays from the region's border
//    toward a centre, the first crossing of each ray.
//  - TraceCoverage (arms): ask for a level, check the traced hits' coverage,
//    ask again where it is thin.
//
// Every move a strategy proposes lies inside the envelope: probe segments are
// clipped to it, and a move that cannot be is skipped (counted), never sent.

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

/// One probe move: travel through `travel` (in order), then probe from the
/// last waypoint toward `target`, stopping on touch. The last travel leg
/// (into the probe start, near the part) must be made as a guarded move
/// (stop on touch, e.g. G38.3): a touch there is reported as `blocked`, so a
/// start that turns out to be in or behind material never becomes a crash.
struct ProbeMove {
  std::vector<Vec3> travel;     ///< machine mm; the first ones lift to clearance when changing contour
  Vec3 target;                  ///< machine mm
  Point2 direction;             ///< in-plane unit direction of the probe
};

/// What a probe move gave.
struct ProbeReport {
  enum class Kind { touched, missed, blocked };  ///< blocked: the start was in contact / in material
  Kind kind = Kind::missed;
  Vec3 position;                ///< ball centre at touch, or at the contact that blocked the move
  bool contact = false;         ///< blocked: `position` is where a guarded leg met the part
};

/// The geometry and machine limits every strategy works with.
struct WalkOptions {
  PlaneFrame frame;
  drivers::Envelope envelope{{0, 0, 0}, {300, 300, 200}};
  double region_min[2] = {0, 0}, region_max[2] = {300, 300};
  double clearance_z = 150;     ///< machine z of moves between contours
  double point_spacing = 2;
  double approach = 5, search = 5, retract = 2;
  double stylus_radius = 1;
  bool curvature_spacing = false;
  int seed_lines = 5;           ///< probe lines per side of the region when seeking contours
  static WalkOptions from(const Config& config, const PlaneFrame& frame);
};

/// Contour-follow on one level (see the file comment).
class ContourFollower {
public:
  /// `seeds`: contours of the level below (plane coordinates, ball centres),
  /// tried from inside when the border does not reach them.
  ContourFollower(double z, WalkOptions options, std::vector<std::vector<Point2>> seeds = {});

  /// The next move, or nullopt when the level is done.
  std::optional<ProbeMove> next();
  bool report(const ProbeReport& outcome);  ///< true: the touch is a hit of the level

  /// Hits per contour, in probing order (plane coordinates and machine points).
  const std::vector<std::vector<LevelHit>>& contours() const noexcept { return contours_; }
  std::vector<LevelHit> hits() const;
  /// Once next() has said the level is done: the moves that take the stylus
  /// out the way it came in (see exit_), ending at clearance; empty when it
  /// already stands where rising is free (the border, after a seed line).
  std::vector<Vec3> leave_path() const;
  std::size_t probes() const noexcept { return probes_; }
  std::size_t skipped_moves() const noexcept { return skipped_; }  ///< moves that would leave the envelope
  std::size_t open_contours() const noexcept { return open_contours_; }  ///< given up before closing

private:
  enum class Phase { seek, follow, done };
  struct Seed {
    Point2 start, end;          ///< probe line in plane coordinates
    bool from_inside;           ///< seeded from the level below: descend at `start`
    int line = -1;              ///< the seed line it runs along (lines_), or none
  };
  /// A seed line across the region, probed from both ends, and the spans of
  /// it that probes have shown free (parameters along a -> b, mm).
  struct Line {
    Point2 a, b;
    std::vector<std::pair<double, double>> known;  ///< probed free, or tried
  };
  std::optional<ProbeMove> make_move(Point2 start, Point2 target, bool lift);
  bool near_known_contour(const Point2& p) const;
  void begin_contour(const Point2& hit, const Vec3& position, const Point2& direction);
  void close_contour(bool closed);
  void seed_from_above(const std::vector<Point2>& contour);
  bool seed_hidden_gaps();
  void plan_follow_probe();

  double z_;
  WalkOptions o_;
  std::vector<Seed> seeds_;
  std::vector<Line> lines_;
  int gap_rounds_ = 0;
  std::size_t next_seed_ = 0;
  Phase phase_ = Phase::seek;
  std::vector<std::vector<LevelHit>> contours_;
  std::vector<Point2> current_;  ///< plane points of the contour being followed
  Point2 normal_{};              ///< predicted outward normal (out of material)
  double step_ = 0;
  /// How far out from the predicted contour the probe starts: the
  /// configured approach, narrowed in a slot whose far wall is nearer.
  double approach_ = 0;
  Point2 pending_predicted_{}, pending_outward_{};
  double travelled_ = 0;
  int misses_ = 0, blocks_ = 0;
  double turn_ = 0;              ///< current extra rotation of the step direction, radians
  std::optional<ProbeMove> pending_;
  Point2 pending_start_{}, pending_dir_{};
  std::size_t probes_ = 0, skipped_ = 0, open_contours_ = 0;
  std::size_t max_hits_ = 0;
  /// The way out after a contour: back to its seed touch and along the seed
  /// line (known free: that probe met nothing before the touch) to where it
  /// started, the region's border or, for a contour seeded from the level
  /// below, the point the stylus came down to. The stylus rises to
  /// clearance only there, never beside the part, where it could be under
  /// an overhang.
  std::vector<Point2> exit_;
};

/// Radial sweep on one level: rays from the border of the region toward its
/// centre (or `centre`), one hit per ray.
class RadialSweep {
public:
  RadialSweep(double z, WalkOptions options, std::optional<Point2> centre = std::nullopt);
  std::optional<ProbeMove> next();
  bool report(const ProbeReport& outcome);  ///< true: the touch is a hit of the level
  const std::vector<LevelHit>& hits() const noexcept { return hits_; }

private:
  double z_;
  WalkOptions o_;
  Point2 centre_;
  double radius_;
  std::size_t rays_, next_ray_ = 0;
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
