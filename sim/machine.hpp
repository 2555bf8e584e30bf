#pragma once
// The simulated machine: a part on a table, a stylus ball on a 3-axis gantry
// (or an arm's hand), probe physics and machine time. Every emulator (GRBL,
// Modbus, arm) and the in-process SimDevice drive one Machine; the protocols
// differ, the physics does not.
//
// A Machine is a synchronous model: move() and probe() compute the whole
// motion at once (where it ends, whether it touched, how long it takes in
// machine time) and commit the end position. An emulator that must show
// motion in progress (status reports, feed hold) plays the returned Motion
// back over time with Motion::at(t) and calls interrupt() to stop part-way.
// Not thread-safe: one owner thread (the emulator's io_context).

#include <cstdint>
#include <memory>
#include <string>

#include "drivers/device.hpp"
#include "drivers/envelope.hpp"
#include "drivers/result.hpp"

namespace lamina::sim {

using drivers::Vec3;

struct MachineOptions {
  drivers::Envelope envelope{{0, 0, 0}, {300, 300, 200}};  ///< travel limits (soft limits), mm
  double stylus_radius_mm = 1.0;
  double noise_sigma_mm = 0.0;        ///< Gaussian noise added to each reported touch
  double pre_travel_mm = 0.0;         ///< trigger lag along the probe direction
  std::uint64_t seed = 1;             ///< seeds noise and touch faults: same seed and same move, same hit
  double max_feed_mm_per_min = 6000;  ///< feeds above are clamped
  double rapid_feed_mm_per_min = 6000;
  double acceleration_mm_per_s2 = 500;
  bool check_shaft = false;           ///< refuse moves that drive the vertical shaft into the part
  Vec3 home_position{0, 0, 200};      ///< where $H / home ends, mm
  double missed_touch_probability = 0;  ///< fault: a touch is not reported (the move runs on)
  double false_touch_probability = 0;   ///< fault: a probe move triggers in free air
  bool require_homing = true;         ///< move/probe before home() fail with not_homed
  double shaft_length_mm = 60;        ///< length of the vertical shaft above the ball (check_shaft)
  /// Contact tolerance: a probe that starts closer than this to touching
  /// (ball-surface gap, or along its path) starts in contact, mm.
  double contact_tolerance_mm = 1e-6;
};

/// One commanded motion as the machine will perform it.
struct Motion {
  Vec3 start, end;         ///< end: where the stylus stops (the trigger point when touched)
  double duration_s = 0;   ///< machine time, trapezoidal profile at feed and acceleration
  bool touched = false;    ///< probe moves only
  Vec3 touch_position;     ///< reported ball centre at trigger (with pre-travel and noise)
  Vec3 contact_position;   ///< true ball centre at first contact (no pre-travel, no noise)
  bool false_touch = false;   ///< fault injected: the trigger fired in free air
  bool missed_touch = false;  ///< fault injected: a real contact was not reported; the move ran on
  Vec3 planned_end;        ///< the commanded target: the profile is planned to reach it
  double cruise_mm_per_s = 0;         ///< feed of the profile (after clamping)
  double acceleration_mm_per_s2 = 0;  ///< of the profile; 0: instantaneous
  /// Position at machine time t in [0, duration_s] along the profile.
  Vec3 at(double t_s) const;
};

class Part;  // sim/part.hpp: a closed triangle mesh placed in machine coordinates

class Machine {
public:
  Machine(std::shared_ptr<const Part> part, MachineOptions options);
  ~Machine();
  Machine(const Machine&) = delete;
  Machine& operator=(const Machine&) = delete;

  const MachineOptions& options() const noexcept;
  Vec3 position() const noexcept;
  bool homed() const noexcept;
  double machine_time_s() const noexcept;  ///< total machine time spent so far
  /// Moves and probes refused so far: each one a real machine would have
  /// crashed on or alarmed at (into the part, starting in contact, outside
  /// its travel, the shaft into the part, not homed, a bad feed).
  std::uint64_t refused_moves() const noexcept;
  /// A command an emulator refused before the machine saw it (GRBL's
  /// error:33, a probe to where the stylus stands): counted with the others.
  void count_refused() noexcept;
  /// Count time spent outside motions: an arm's operator tracing by hand.
  void spend_time(double seconds) noexcept;

  /// Homing cycle: ends at options().home_position.
  drivers::Result<Motion> home();
  /// Straight move; an error (outside_envelope, probe_in_contact: the ball
  /// would hit the part on the way) leaves the machine where it was.
  drivers::Result<Motion> move(Vec3 target, double feed_mm_per_min);
  /// Probe move toward target, stopping at the first contact of the stylus
  /// ball with the part (exact to 1 um). Starting in contact or inside
  /// material is an error (probe_in_contact). A miss is touched == false.
  drivers::Result<Motion> probe(Vec3 target, double feed_mm_per_min);
  /// The machine was stopped at time t_s of `motion` (feed hold, reset).
  void interrupt(const Motion& motion, double t_s);
  /// Place the stylus directly (an arm's hand), no physics check.
  void set_position(Vec3 p) noexcept;

  /// The part on the table (may be null: an empty table).
  const std::shared_ptr<const Part>& part() const noexcept;
  /// Machine time of a straight move of `length_mm` at `feed_mm_per_min` from
  /// rest to rest (trapezoidal profile with the machine's acceleration).
  double move_time_s(double length_mm, double feed_mm_per_min) const noexcept;

private:
  drivers::Result<Motion> move_checked(Vec3 target, double feed_mm_per_min);
  drivers::Result<Motion> probe_checked(Vec3 target, double feed_mm_per_min);
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace lamina::sim
