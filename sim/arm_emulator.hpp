#pragma once
// An articulated digitizer arm (DESIGN.md section 4.6) on a pseudo-terminal
// or TCP: a simulated operator traces the part's section at each level
//
//   z = FROM, FROM + STEP, ... <= TO        (--trace-levels FROM:TO:STEP, mm)
//
// holding the stylus ball against the part and moving it along each contour
// at hand speed with seeded hand jitter: the ball centre follows the curve of
// the level plane at the stylus radius from the part (the part's distance
// query, tracked by marching squares), so it passes over cracks, slits and
// notches the ball cannot enter, as a hand would. The arm streams about
// 100 samples per second of machine time:
//
//   # lamina-sim arm ready: send any byte to start the trace
//   P <t_ms> <x> <y> <z> <buttons>      bit 0: take point, bit 1: end of level
//   # level 2 z=12.000 contours=1
//   # trace done
//
// The operator waits (samples at rest, buttons 0) until the host sends its
// first byte, so a driver that connects late misses nothing; after the last
// level the arm keeps streaming rest samples. Take point is pressed every
// point_spacing_mm along a contour; end of level on the level's last sample
// (alone on an empty level).
//
// The section is cut from the part's triangle mesh directly (every triangle
// crossing the plane gives a segment; segments are chained through shared
// edges into closed contours), so it works for any closed mesh.
//
// Faults (sim/fault_spec.hpp): drop=, corrupt= on every byte; delay=MS holds
// each line back MS real ms; disconnect-after=S / disconnect-commands=N (N
// lines sent) take the link down once, reconnect-after=S brings it back;
// silence-after=N stops the stream after N lines with the link up (a
// dropout) until faults are disabled through EmulatorControl. alarm-at=,
// miss=, false-touch= do not apply to an arm.

#include <atomic>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include <spdlog/logger.h>

#include "drivers/result.hpp"
#include "sim/fault_spec.hpp"
#include "sim/emulator_link.hpp"
#include "sim/machine.hpp"

namespace lamina::sim {

struct ArmEmulatorOptions {
  std::string pty_link;             ///< serve on a pty with this symlink, or
  std::string host = "127.0.0.1";   ///< (pty_link empty) listen on host:port
  int port = 0;
  double from_z_mm = 0, to_z_mm = 0, step_z_mm = 1;
  double rate_hz = 100;             ///< samples per second of machine time
  double hand_speed_mm_per_s = 40;
  double point_spacing_mm = 2.0;    ///< take point every this far along a contour
  double jitter_mm = 0.02;          ///< hand jitter, one sigma, per axis
  FaultSpec faults;
  double time_scale = 1.0;
  std::uint64_t seed = 1;
  std::function<void(const std::string& endpoint)> on_ready;
  std::shared_ptr<EmulatorControl> control;  ///< optional; commands counts lines sent
};

/// The closed contours of the part's section by the plane z (mm), each a
/// loop of points without the closing repeat, in machine coordinates.
std::vector<std::vector<Vec3>> section_contours(const Machine& machine, double z_mm);

/// Serve until `stop` becomes true (checked every 20 ms). Blocking.
drivers::Result<void> run_arm_emulator(Machine& machine, const ArmEmulatorOptions& options,
                                       std::shared_ptr<spdlog::logger> log, const std::atomic<bool>& stop);

}  // namespace lamina::sim
