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
  std::uint64_t seed = 1;             ///< seeds noise and touch faults: same seed, same hits
  double max_feed_mm_per_min = 6000;  ///< feeds above are clamped
  double rapid_feed_mm_per_min = 6000;
  double acceleration_mm_per_s2 = 500;
  bool check_shaft = false;           ///< refuse moves that drive the vertical shaft into the part
  Vec3 home_position{0, 0, 200};      ///< where $H / home ends, mm
  double missed_touch_probability = 0;  ///< fault: a touch is not reported (the move runs on)
  double false_touch_probability = 0;   ///< fault: a probe move triggers in free air
};

/// One commanded motion as the machine will perform it.
struct Motion {
  Vec3 start, end;         ///< end: where the stylus stops (the trigger point when touched)
  double duration_s = 0;   ///< machine time, trapezoidal profile at feed and acceleration
  bool touched = false;    ///< probe moves only
  Vec3 touch_position;     ///< reported ball centre at trigger (with pre-travel and noise)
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

private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace lamina::sim
