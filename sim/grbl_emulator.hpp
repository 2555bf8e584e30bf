#pragma once
// GRBL 1.1 (DESIGN.md section 4.4) on a pseudo-terminal or a TCP socket,
// playing a sim::Machine back in machine time.
//
//   driver / terminal                 emulator (one thread, Asio)
//     |  ^X  (real-time, any time) -->  soft reset: "\r\nGrbl 1.1h ['$' for help]\r\n"
//     |  ?   (real-time)         -->  <Idle|MPos:x,y,z|FS:f,0>
//     |  G0 X10 Y10 Z50 \n      -->  128-byte RX buffer -> planner (15 blocks) -> "ok" when queued
//     |  G38.3 Z0 F300 \n       -->  waits for the planner, probes, "[PRB:x,y,z:1]" "ok"
//     |  !  ~                   -->  feed hold (Hold:0) / cycle start
//
// As on the real firmware: bytes beyond the 128-byte receive buffer are lost
// (so a sender must count characters), lines over 80 characters get
// error:11, '\r' and '\n' both end a line (an empty line answers ok), G-code
// is locked out (error:9) in the Alarm state, which start-up enters when
// homing is enabled ($22=1) until $H or $X. A soft-limit ($20=1) or hard-limit
// alarm is critical: "[MSG:Reset to continue]" and nothing but '?' and ^X is
// served until a reset. A reset while moving loses position: ALARM:3.
//
// Not emulated (error:3 / error:20): $C check mode, $J jogging, $SLP, $N
// start-up lines, arcs (G2/G3), offsets (G10, G28, G30, G92); G38.4/G38.5
// start in contact and report contact lost at once (the model's stylus never
// rests inside the surface).
//
// Faults (sim/fault_spec.hpp): drop= and corrupt= act on every byte sent;
// delay=MS holds every reply back MS real milliseconds; disconnect-after=S
// (machine seconds) / disconnect-commands=N take the link down once (pty and
// link removed, or TCP client and listener closed), reconnect-after=S (machine
// seconds) brings it back at the same path / port, as a power cycle;
// alarm-at=N raises ALARM:1 (hard limit) instead of executing command N;
// miss= and false-touch= act in the Machine.

#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>

#include <spdlog/logger.h>

#include "drivers/result.hpp"
#include "sim/emulator_link.hpp"
#include "sim/fault_spec.hpp"
#include "sim/machine.hpp"

namespace lamina::sim {

struct GrblEmulatorOptions {
  std::string pty_link;             ///< serve on a pty with this symlink, or
  std::string host = "127.0.0.1";   ///< (pty_link empty) listen on host:port, one client at a time
  int port = 0;                     ///< 0 picks a free port (see control->port)
  FaultSpec faults;
  double time_scale = 1.0;          ///< machine time runs this many times faster than real time
  std::uint64_t seed = 1;           ///< seeds byte faults
  bool homing_enabled = true;       ///< $22: start-up in Alarm until $H or $X
  bool soft_limits = true;          ///< $20: a target beyond travel is ALARM:2
  /// Called once on the emulator thread when the link is first up, with the
  /// link path or "HOST:PORT". Must not block.
  std::function<void(const std::string& endpoint)> on_ready;
  std::shared_ptr<EmulatorControl> control;  ///< optional
};

/// Serve until `stop` becomes true (checked every 20 ms). Blocking; logs
/// through `log`, prints nothing. An error when the link cannot be set up.
drivers::Result<void> run_grbl_emulator(Machine& machine, const GrblEmulatorOptions& options,
                                        std::shared_ptr<spdlog::logger> log, const std::atomic<bool>& stop);

}  // namespace lamina::sim
