#pragma once
// Moves the stylus so that it never cuts through the part it is probing.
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
//  - rise():    straight up to a height: plain in the column the stylus came
//               down, guarded anywhere else, and back along the trail when
//               the way up is blocked;
//  - retrace(): back along the trail to where the stylus last stood at
//               clearance height.
//
// A touch point is never on the trail (the stylus is in contact there): the
// caller backs off with move() and those positions are.

#include <cstddef>
#include <functional>
#include <vector>

#include "drivers/device.hpp"

namespace lamina::daemon {

class StylusMotion {
public:
  StylusMotion(drivers::Device& device, double clearance_z, double travel_feed_mm_per_min);

  drivers::Result<drivers::Vec3> move(const drivers::Vec3& to);
  /// Touched: the stylus has gone back to where the move started, and
  /// `position` is the contact.
  drivers::Result<drivers::ProbeOutcome> guarded(const drivers::Vec3& to, double feed_mm_per_min);
  /// A probe move: a miss is recorded, a touch is left for the caller to back off from.
  drivers::Result<drivers::ProbeOutcome> probe(const drivers::Vec3& to, double feed_mm_per_min);
  drivers::Result<void> rise(double z);
  drivers::Result<void> retrace();
  /// The position is not known any more (a new scan, a restart): the trail starts again.
  void forget() { trail_.clear(); }
  /// Told every position the machine reports while this moves it: where a
  /// move ended, where a probe touched or stopped, a status asked for (the
  /// scan's status shows the stylus from it).
  void on_position(std::function<void(const drivers::Vec3&)> observer) { observer_ = std::move(observer); }

  std::size_t guarded_moves() const noexcept { return guarded_; }
  std::size_t retraces() const noexcept { return retraces_; }

private:
  void reached(const drivers::Vec3& p);
  void saw(const drivers::Vec3& p) const {
    if (observer_) observer_(p);
  }
  bool in_descent_column(const drivers::Vec3& p) const;

  drivers::Device& device_;
  double clearance_z_;
  double travel_feed_;
  std::vector<drivers::Vec3> trail_;  ///< trail_[0] at clearance height when not empty
  std::size_t guarded_ = 0, retraces_ = 0;
  std::function<void(const drivers::Vec3&)> observer_;
};

}  // namespace lamina::daemon
