#pragma once
// A Modbus table (DESIGN.md section 4.5) served by libmodbus over TCP or over
// RTU on a pseudo-terminal, playing a sim::Machine back in machine time.
//
//   client                         emulator (one thread, poll() loop)
//     | write holding 0-7  ------>  targets, feed, mode stored
//     | write holding 8 = 1 ----->  command taken: register zeroed, Machine::probe()
//     | read input 0-14   ------>  status "moving" until the Motion's duration
//     |   ...                       (scaled by time_scale) has passed, then
//     | read input 0-14   ------>  "in position"/"touched", sequence + 1, touch latched
//
// RTU: the emulator owns the master side of a sim::Pty and hands its fd to a
// libmodbus RTU context (modbus_set_socket; the RTU backend only read()s,
// write()s and select()s on it). The client opens the link path with its own
// libmodbus RTU context exactly as it would open /dev/ttyUSB0.
//
// Faults (sim/fault_spec.hpp): modbus-exception=N (exception 4 on request N,
// 2N, ...), silence-after=N (no reply after N requests, link stays up),
// delay=MS (every reply MS late), disconnect-after=S (machine seconds) /
// disconnect-commands=N (the link goes away: sockets closed and the listener
// removed, or the pty and its link removed), reconnect-after=S (comes back on
// the same port / link path). miss= and false-touch= act in the Machine.
// drop=P and corrupt=P damage the reply frames, seeded by `seed`: every
// reply goes from libmodbus through a socket pair to the emulator, which
// damages its bytes and writes them to the link. RTU: any byte may be
// dropped or corrupted (the client sees a CRC error, a wrong unit, or a
// short frame and a timeout). TCP: any byte may be dropped (a short reply:
// a timeout, or a misframed one); corruption hits only the MBAP header and
// the function code, the bytes a Modbus/TCP client can check, since on a
// real network TCP's checksum guards the payload.

#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>

#include <spdlog/logger.h>

#include "drivers/modbus_map.hpp"
#include "drivers/result.hpp"
#include "sim/fault_spec.hpp"
#include "sim/machine.hpp"

namespace lamina::sim {

enum class ModbusTransport { tcp, rtu };

/// Live knobs and counters shared with a test or a supervisor; all atomic, so
/// any thread may read or set them while run_modbus_emulator() runs.
struct ModbusEmulatorControl {
  std::atomic<bool> faults_enabled{true};   ///< false: the FaultSpec is ignored from now on
  std::atomic<std::uint64_t> requests{0};   ///< requests received (all units)
  std::atomic<std::uint64_t> commands{0};   ///< command-register writes taken
  std::atomic<std::uint64_t> exceptions{0}; ///< exception replies sent
  std::atomic<std::uint64_t> disconnects{0};
  std::atomic<std::uint64_t> dropped_bytes{0};    ///< reply bytes dropped by drop=
  std::atomic<std::uint64_t> corrupted_bytes{0};  ///< reply bytes corrupted by corrupt=
  std::atomic<std::uint64_t> damaged_replies{0};  ///< replies with at least one damaged byte
  std::atomic<bool> listening{false};       ///< the link is up (false while disconnected)
  std::atomic<int> port{0};                 ///< TCP port actually bound (useful with port 0)
};

struct ModbusEmulatorOptions {
  ModbusTransport transport = ModbusTransport::tcp;
  std::string host = "127.0.0.1";   ///< tcp: address to listen on
  int port = 1502;                  ///< tcp: 0 picks a free port (see control->port)
  std::string pty_link;             ///< rtu: symlink made to the pty slave
  int baud = 115200;                ///< rtu: nominal (a pty has no line speed)
  char parity = 'N';                ///< rtu: nominal
  int unit = 1;                     ///< the unit (slave) id answered; TCP answers any unit
  drivers::ModbusRegisterMap map;   ///< default: DESIGN.md section 4.5
  FaultSpec faults;
  double time_scale = 1.0;          ///< machine time runs this many times faster than real time
  std::uint64_t seed = 1;           ///< seeds drop= and corrupt=
  /// Called once on the emulator thread when the link is first up, with
  /// "HOST:PORT" (tcp, the bound port) or the link path (rtu). Must not block.
  std::function<void(const std::string& endpoint)> on_ready;
  std::shared_ptr<ModbusEmulatorControl> control;  ///< optional
};

/// Serve until `stop` becomes true (checked at least every 50 ms). Blocking;
/// prints nothing (logs through `log`). An error when the link cannot be set
/// up (port in use, pty failure, bad map).
drivers::Result<void> run_modbus_emulator(Machine& machine, const ModbusEmulatorOptions& options,
                                          std::shared_ptr<spdlog::logger> log,
                                          const std::atomic<bool>& stop);

}  // namespace lamina::sim
