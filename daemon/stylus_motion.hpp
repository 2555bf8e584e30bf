#pragma once
// Moves the stylus so that it never cuts through the part it is probing, and
// measures what each motion costs.
//
// The planner's moves stay beside the contour it follows, but where the part
// overhangs (the arch of a handle, a knot's loop) a straight move out of where
// the last probe left the stylus can cross material. A real table would crash
// there; the simulator refuses the move. StylusMotion keeps the trail: the
// positions the stylus has stood at, free, since it last stood at clearance
// height. Every segment between two of them was travelled, so going back
// along the trail is free. A move is then one of
//
//  - move():    plain, for a segment the caller knows is free (back along a
//               probe line, out along a seed line);
//  - guarded(): a probe move that stops on contact and backs off to where it
//               started, for a segment nothing says is free;
//  - probe():   a measuring probe move at the touch feed;
//  - rise():    straight up to a height: plain in the column the stylus came
//               down, guarded anywhere else, and back along the trail when
//               the way up is blocked;
//  - retrace(): back along the trail to where the stylus last stood at
//               clearance height.
//
// A touch point is never on the trail (the stylus is in contact there): the
// caller backs off with move() and those positions are.
//
// Every operation is metered (MachineClock: the machine's own clock when it
// keeps one, else the wall clock) into ProbingStats by what it was (section
// 4.10), and every move the machine refuses or alarms on is counted there:
// on a good scan there are none. A zero-length move or probe is never sent
// (GRBL answers a probe to where it stands with error:33).

#include <cstddef>
#include <functional>
#include <string>
#include <vector>

#include "daemon/probing_stats.hpp"
#include "drivers/device.hpp"

namespace lamina::daemon {

/// Machine time: the device's own clock (a simulated machine runs faster
/// than real time, or does not wait at all), else the wall clock's.
class MachineClock {
public:
  explicit MachineClock(drivers::Device& device);
  double now();  ///< s
  bool own() const noexcept { return own_; }  ///< the device keeps its own clock

private:
  drivers::Device& device_;
  bool own_ = false;
};

/// Device errors that are the machine refusing or alarming on a command (a
/// move into the part, a probe starting in contact, a target outside its
/// travel, a command rejected), as opposed to a link or timeout fault.
bool is_refusal(const drivers::Error& error) noexcept;

class StylusMotion {
public:
  /// `clock` and `stats` (both or neither) meter every operation.
  StylusMotion(drivers::Device& device, double clearance_z, double travel_feed_mm_per_min,
               MachineClock* clock = nullptr, ProbingStats* stats = nullptr);

  drivers::Result<drivers::Vec3> move(const drivers::Vec3& to);
  /// Touched: the stylus has gone back along the move by `backoff` mm (0:
  /// to where the move started), and `position` is the contact.
  drivers::Result<drivers::ProbeOutcome> guarded(const drivers::Vec3& to, double feed_mm_per_min, double backoff = 0);
  /// A measuring probe move: a miss is recorded, a touch is left for the caller to back off from.
  drivers::Result<drivers::ProbeOutcome> probe(const drivers::Vec3& to, double feed_mm_per_min);
  drivers::Result<void> rise(double z);
  drivers::Result<void> retrace();
  /// The homing cycle (metered as homing); the trail starts again where it ends.
  drivers::Result<drivers::Vec3> home();
  /// The position is not known any more (a new scan, a restart): the trail starts again.
  void forget() {
    trail_.clear();
    known_ = false;
  }
  /// Where the stylus stands (asks the machine when it is not known).
  drivers::Result<drivers::Vec3> position();
  /// Ask the machine where it is next time (after a refusal or an alarm).
  void forget_position() { known_ = false; }
  /// Back to the last position the stylus stood at free (from where a
  /// refused move left it): plain, along the way it came. Where it stands then.
  drivers::Result<drivers::Vec3> step_back();
  /// Tells every position the machine reports while this moves it: where a
  /// move ended, where a probe touched or stopped, a status asked for (the
  /// scan's status shows the stylus from it).
  void on_position(std::function<void(const drivers::Vec3&)> observer) { observer_ = std::move(observer); }
  /// Told every refusal (its message), after it is counted.
  void on_refusal(std::function<void(const std::string&)> observer) { refusal_observer_ = std::move(observer); }

  std::size_t guarded_moves() const noexcept { return guarded_; }
  std::size_t retraces() const noexcept { return retraces_; }

private:
  void reached(const drivers::Vec3& p);
  void saw(const drivers::Vec3& p) const {
    if (observer_) observer_(p);
  }
  bool in_descent_column(const drivers::Vec3& p) const;
  /// Runs `op` (which returns a Result) metered as `kind`, counting a refusal.
  template <class Op>
  auto metered(MotionKind kind, Op op) -> decltype(op());
  void count(MotionKind kind, double seconds);
  void refused(const drivers::Error& error);
  bool same(const drivers::Vec3& a, const drivers::Vec3& b) const;
  MotionKind kind_of(const drivers::Vec3& from, const drivers::Vec3& to) const;

  drivers::Device& device_;
  double clearance_z_;
  double travel_feed_;
  MachineClock* clock_;
  ProbingStats* stats_;
  std::vector<drivers::Vec3> trail_;  ///< trail_[0] at clearance height when not empty
  drivers::Vec3 at_{};                ///< last position the machine reported (valid when known_)
  bool known_ = false;
  std::size_t guarded_ = 0, retraces_ = 0;
  std::function<void(const drivers::Vec3&)> observer_;
  std::function<void(const std::string&)> refusal_observer_;
};

}  // namespace lamina::daemon
