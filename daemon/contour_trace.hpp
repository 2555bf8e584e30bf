#pragma once
// ContourTrace: follows one contour of one level from its first touch until
// it closes, one step at a time (the Step protocol of daemon/planner.hpp).
//
// Each step predicts the next surface point Q from the contour so far (the
// circle through the last touches, continued by the step length), hops there
// in the level plane, guarded, to a start `a` outside Q along the predicted
// normal, and probes inward at the touch feed:
//
//        material |       Q = predicted point, n = outward normal there
//                 |<- a ->S      S = Q + a n: the hop ends here (guarded)
//   P(k) . . . . .Q . . . .      the probe runs from S toward Q - search n
//                 |
//
// The approach `a` is the configured one until the contour has shown how
// well it is predicted; then three times the recent prediction error plus a
// floor, never more than the configured approach. A surface further out than
// predicted stops the guarded hop (no harm: the probe watched it) and the
// next step probes toward that contact from where the hop backed off; a
// surface further in than `search` is a miss, and the next step turns toward
// the material with a shorter step and the configured approach again.
//
// The step is point_spacing, or with curvature_spacing the chord a curve of
// the measured curvature allows within a tenth of point_spacing of sagitta:
// between half and twice point_spacing.
//
// The material is kept on the left of travel, so one rule follows an outer
// wall (from outside) and a hole (from inside it). `coarse` traces find only
// the outline (the survey's): every probe is a guarded move at the travel
// feed, and its contact is the point.

#include <cstddef>
#include <deque>
#include <optional>
#include <vector>

#include "daemon/planner.hpp"

namespace lamina::daemon {

class ContourTrace {
public:
  /// `first`: the first touch (ball centre, plane coordinates), met by a probe
  /// going `direction` (toward the material); the stylus stands at `at`.
  ContourTrace(const WalkOptions& options, double z, Point2 first, Point2 direction, Point2 at, bool coarse = false);

  std::optional<Step> next();
  /// The outcome of the step next() gave; true when a touch became a point of the contour.
  bool report(const StepReport& outcome);

  bool done() const noexcept { return done_; }
  bool closed() const noexcept { return closed_; }
  /// The contour's points in order (ball centres) and each one's probe direction.
  const std::vector<Point2>& points() const noexcept { return points_; }
  const std::vector<Point2>& directions() const noexcept { return directions_; }
  /// Where the stylus stands (plane), free.
  Point2 at() const noexcept { return at_; }
  std::size_t steps() const noexcept { return steps_; }
  std::size_t misses() const noexcept { return misses_total_; }
  std::size_t hop_stops() const noexcept { return hop_stops_; }

private:
  struct Prediction {
    Point2 point, normal;   ///< predicted surface point (ball centre) and outward normal there
  };
  Prediction predict() const;
  /// A touch at `hit`: true when it became the contour's next point.
  bool accept(Point2 hit, Point2 direction, std::optional<Prediction> predicted);
  void turn_toward_material();
  void give_up() { done_ = true; }
  Vec3 machine(Point2 p) const { return o_.frame.to_machine(p, z_); }
  Point2 plane(const Vec3& p) const { return o_.frame.to_plane(p); }
  double min_step() const noexcept { return 0.5 * o_.point_spacing; }
  double max_step() const noexcept { return o_.curvature_spacing ? 2 * o_.point_spacing : o_.point_spacing; }
  double floor_approach() const noexcept { return 0.15 * o_.point_spacing; }

  WalkOptions o_;
  double z_;
  bool coarse_;
  std::vector<Point2> points_, directions_;
  Point2 at_;
  Point2 tangent_;              ///< unit, along travel at the last point (material on its left)
  double curvature_ = 0;        ///< signed, 1/mm: positive turns left (toward the material)
  double last_kappa_ = 0;       ///< the last step's own curvature estimate
  double farthest_ = 0;         ///< from the first point, mm: a contour closes only once it went away
  double step_;
  double turn_ = 0;             ///< extra rotation of the step after misses (+) or blocks (-), radians
  double approach_;
  bool narrowed_ = false;       ///< the approach was cut short by a slot's far wall
  std::deque<double> errors_;   ///< recent |prediction error| along the normal, mm
  double travelled_ = 0;
  double turned_ = 0;           ///< signed sum of the turns between successive chords, radians
  Point2 chord_{};              ///< unit, the last chord (from the point before the last to the last)
  int misses_ = 0, blocks_ = 0;
  std::size_t misses_total_ = 0, hop_stops_ = 0, steps_ = 0;
  /// The step in flight: what it predicted, and whether it probes toward a contact.
  std::optional<Prediction> pending_;
  std::optional<Point2> contact_;  ///< a guarded hop met the part here: probe toward it next
  Point2 pending_direction_{};
  std::size_t max_points_;
  bool done_ = false, closed_ = false;
};

}  // namespace lamina::daemon
