#pragma once
// LevelWalk: a table's contour-follow walk of one level (the Step protocol of
// daemon/planner.hpp). It finds every contour of the level and follows each
// with a ContourTrace, in this order:
//
//  1. predicted contours: those of the nearest finished level below (and, on
//     a level inserted between two, above). Each is sought along its normal
//     at one of its points: a guarded line at the travel feed from well
//     outside to well inside it, then a measuring probe at the contact. A
//     point of a predicted contour that no contour followed so far comes
//     near is sought again (a contour that split in two). A hole is entered
//     from above, down a column known free or by a guarded descent.
//  2. a search for every piece no prediction gave: parallel guarded lines at
//     the travel feed, min_feature + one stylus radius apart, so that any
//     piece min_feature across crosses one (its ball-centre width is
//     min_feature + 2 radii), over the area inside the fences the survey
//     certified (daemon/search_map.hpp), or over the whole search region
//     (and a stylus radius beyond) before there are any. The lines skip the
//     contours already followed; a contact off every known contour is a new
//     piece, probed and followed, and the search goes on.
//  3. holes no prediction gave: the columns of a lattice inside each outer
//     contour are come down from above, once per scan (the search map keeps
//     how far down each one is free); a column free at this level inside
//     material is a hole, followed from inside.
//
// Every leg is guarded but those back along a line the stylus swept, so an
// unexpected contact stops the machine and becomes information; a contact on
// the way somewhere off every known contour is a piece, followed there and
// then. The walk's choices depend on the finished levels and on what its own
// probes found, not on where the stylus happened to stand when it began, so
// a level probed again after a restart gets the hits it got before.

#include <cstddef>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "daemon/contour_trace.hpp"
#include "daemon/planner.hpp"
#include "daemon/search_map.hpp"

namespace lamina::daemon {

/// A contour of a finished level as a later walk sees it.
struct KnownContour {
  std::vector<Point2> points;   ///< ball centres, plane coordinates, closed
  bool hole = false;            ///< bounds free space inside material (odd depth in the forest)
};

/// A finished level's contours.
struct LevelPrediction {
  double z = 0;
  std::vector<KnownContour> contours;
  std::optional<Point2> last_hit;  ///< where its walk ended (its last journaled hit)
};

/// What a level's walk starts from.
struct WalkContext {
  double z = 0;
  Vec3 at;                                 ///< where the stylus stands
  std::vector<LevelPrediction> nearby;     ///< finished levels, nearest first (below, then above for an inserted level)
  SearchMap* map = nullptr;                ///< the scan's; null: no fences, free columns kept for this level only
};

/// A contour the walk followed.
struct FoundContour {
  std::vector<Point2> points, directions;
  bool closed = false;
  bool hole = false;             ///< followed from inside free space enclosed by material
  std::string found_by;          ///< "prediction", "search", "hole search"
};

class LevelWalk {
public:
  LevelWalk(const WalkOptions& options, WalkContext context);

  std::optional<Step> next();
  /// True when a touch became a hit of the level (in order, contour by contour).
  bool report(const StepReport& outcome);

  const std::vector<FoundContour>& contours() const noexcept { return found_; }
  /// How the level was searched (report.json `levels[].search`).
  nlohmann::json search_report() const;

private:
  enum class Phase { predicted, search, holes, done };
  /// What the step in flight was for.
  enum class Action { none, follow, contact_probe, seek, sweep, descend, hole_line };

  std::optional<Step> start_next_seek();
  std::optional<Step> start_next_sweep();
  std::optional<Step> start_next_descent();
  void handle_route_block(Point2 contact, const Vec3& at);
  /// Legs from the stylus to `to` on this level.
  std::vector<Leg> route(Point2 to);
  /// Legs from `from` to `to` on the level `level` round what is known there.
  bool in_plane(Point2 from, Point2 to, double level, std::vector<Leg>& legs) const;
  /// Legs up to clearance, over, and down to `to` on this level (plain down a
  /// column known free).
  std::vector<Leg> from_above(Point2 to, bool known_free) const;
  bool clear(Point2 a, Point2 b) const;
  bool near_found(Point2 p, double tolerance) const;
  bool inside_found_hole(Point2 p, double margin) const;
  /// A touch (probed going `direction`) on a wall a closed contour of this walk followed.
  bool on_followed(Point2 touch, Point2 direction) const;
  void probe_toward(Point2 contact, const std::string& found_by, bool hole);
  void finish_trace();
  void build_search_lines();
  void cut_search_lines(const std::vector<Point2>& contour);
  void build_cells();
  Point2 reference() const;

  Vec3 machine(Point2 p) const { return o_.frame.to_machine(p, z_); }
  Vec3 above(Point2 p) const {
    Vec3 m = machine(p);
    m.z = o_.clearance_z;
    return m;
  }
  Point2 plane(const Vec3& p) const { return o_.frame.to_plane(p); }
  double level_of(const Vec3& p) const { return o_.frame.level_of(p); }
  bool on_level(const Vec3& p) const;
  double growth() const noexcept { return 3 * o_.level_spacing; }
  double backoff() const noexcept { return std::max(0.15 * o_.point_spacing, 0.25 * o_.point_spacing); }
  double search_spacing() const noexcept { return o_.min_feature + o_.stylus_radius; }

  WalkOptions o_;
  double z_;
  WalkContext context_;
  SearchMap own_map_;           ///< when the context brings none
  SearchMap& map() { return context_.map ? *context_.map : own_map_; }
  const SearchMap& map() const { return context_.map ? *context_.map : own_map_; }
  Vec3 at_;
  bool started_ = false;         ///< a step has run: `at_` is the walk's own
  Phase phase_ = Phase::predicted;
  Action action_ = Action::none;
  std::optional<Step> pending_;  ///< a step decided in report(), sent by next()
  int route_failures_ = 0;       ///< for the current task: the next route goes over the top
  std::size_t route_legs_ = 0;   ///< legs of the step in flight (its last one is the task's own)

  // predicted contours
  struct Seek {
    std::vector<Point2> points;
    bool hole = false;
    int tries = 0;
    bool done = false;
  };
  std::vector<Seek> seeks_;
  std::optional<std::size_t> seeking_;

  // the contour being followed
  std::unique_ptr<ContourTrace> trace_;
  std::string probe_found_by_, trace_found_by_;
  bool probe_hole_ = false, trace_hole_ = false;
  Point2 probe_direction_{};
  std::vector<FoundContour> found_;
  std::vector<Point2> touches_on_followed_;  ///< contact probes that met a followed contour (no new trace)

  // the search lines
  struct SearchLine {
    Point2 a, b;                                  ///< across the area, a -> b
    std::vector<std::pair<double, double>> todo;  ///< spans (mm from a) still to sweep
  };
  std::vector<SearchLine> lines_;
  bool lines_built_ = false;
  bool whole_region_ = false;    ///< no certified fences: the lines cover the search region
  std::size_t sweep_line_ = 0;
  double sweep_from_ = 0, sweep_to_ = 0;

  // hole columns
  std::vector<std::pair<long, long>> cells_;
  bool cells_built_ = false;
  std::size_t next_cell_ = 0;
  std::optional<double> tour_level_;  ///< the descents' travel height while above the part (level coordinate)
  bool descent_from_clearance_ = true; ///< the descent in flight came down from clearance height
  Point2 hole_seed_{};

  // what the report says
  std::size_t predicted_ = 0, predicted_found_ = 0, predicted_missing_ = 0, found_by_search_ = 0, holes_found_ = 0;
  std::size_t sweeps_ = 0, descents_ = 0, unreachable_holes_ = 0, route_blocks_ = 0, pieces_on_the_way_ = 0;
  double search_mm_ = 0;
};

}  // namespace lamina::daemon
