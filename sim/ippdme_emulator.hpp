#pragma once
// A CMM controller as an I++ DME server (DESIGN.md section 4.8, IPPDME.md)
// on TCP, one client at a time, playing a sim::Machine back in machine time.
//
//   client                                   server
//     00001 StartSession()          ------>   00001 &   00001 %
//     00007 PtMeas(X(150),Y(125),Z(30),IJK(0,-1,0))
//                                   ------>   00007 &          (at once)
//                                             ... approach, search, retract in machine time ...
//                                             00007 # X(150),Y(124.0003),Z(30),IJK(0,-1,0),ER(1)
//                                             00007 %
//     E0001 AbortE()                ------>   E0001 &, the running command ends with
//                                             ! Error(2, 0006, ...), E0001 %
//
// It answers as a conservative real controller would:
//  - a command is acknowledged with `&` as it is read and executed in order;
//    event commands (AbortE, GetErrStatusE) go to a fast queue and run at once;
//  - two commands in one read are a protocol error: `E0000 ! Error(3, 0008, ...)`,
//    neither is taken, and the server enters its error state;
//  - an error of severity 2 or more aborts every pending command; until
//    ClearAllErrors() only GetErrStatusE, GetXtdErrStatus, ClearAllErrors and
//    AbortE are taken, the rest get Error(2, 0514, ..., "Use ClearAllErrors to continue");
//  - StartSession during a session is error 0008; a session survives its
//    client (the next client must EndSession first); GetDMEVersion gives
//    `version`, or error 0501 for a "1.3" or "1.4" server;
//  - PtMeas (IPPDME.md, "Motion and points"): a hit is the ball centre on the
//    part, IJK its surface normal there, ER the ball radius; no contact
//    before the end of search is Error(2, 1006) and the stylus stays at the
//    end of search; a GoTo (or a PtMeas approach) that meets the part stops
//    at the contact with Error(2, 1001, "Illegal touch"); a target outside
//    the machine is Error(3, 1008); motion before Home() is Error(3, 0508);
//  - tools "TouchProbe" (active at power-on) and "ScanProbe" (an analog
//    scanning probe), both with the machine's ball; Tool.PtMeasPar.Approach,
//    Search, Retract and Speed, Tool.GoToPar.Speed, Tool.ScanPar.Speed and
//    Retract with Def/Min/Max; a value outside Min/Max is clamped with
//    warning 0504; Act returns to Def on ChangeTool, which takes
//    k_tool_change_s of machine time when it changes the tool;
//  - ScanUnknownHint, ScanUnknownDensity and ScanInPlaneEndIsSphere (the
//    1.4.3 form with 21 numbers, or the 1.4 form with 17 when `version` is
//    "1.4" or "1.3"): the ball follows the part's real section in the plane,
//    reporting a point every StepW along it as OnScanReport says (bare
//    numbers, several points to a line), at Tool.ScanPar.Speed, slowing
//    where the path bends (centripetal acceleration), until the stop sphere.
//
// Quirks of servers the project did not write, for the client's tests:
// LF instead of CR LF, the items of a point in another order, unquoted error
// strings, unsolicited E0000 position reports while a motion runs, a slow '&'
// with strict pacing (a command before the previous '&' is error 0008).
//
// Faults (sim/fault_spec.hpp): drop= and delay= act on every line sent;
// corrupt= on the tag and marker of a line (TCP's checksum guards the rest
// on a real network); disconnect-after / disconnect-commands /
// reconnect-after take the link down and bring it back (the session stays
// open, as on a controller whose client vanished); alarm-at=N raises an
// unsolicited severity-2 error (E0000 ! Error(2, 0006, ...)) as command N
// runs, which aborts it; silence-after=N stops answering after N commands;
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

/// Machine time a tool change takes, s.
inline constexpr double k_tool_change_s = 12.0;

struct IppdmeQuirks {
  bool lf_only = false;          ///< lines end in LF, not CR LF
  bool reordered_fields = false; ///< a point's items as IJK, ER, Z, Y, X
  bool unquoted_errors = false;  ///< Error(2, 1006, PtMeas, Surface not found)
  bool events = false;           ///< E0000 # X(), Y(), Z() every 50 ms of real time while moving
  /// '&' this many real milliseconds after the command ("slow-ack": 20); a
  /// command that comes before it is a protocol error (0008), as on a strict server.
  double ack_delay_ms = 0;
};

/// "lf,reordered,unquoted,events,slow-ack" (any subset, comma separated); throws
/// std::invalid_argument naming an unknown item.
IppdmeQuirks parse_ippdme_quirks(const std::string& list);

struct IppdmeEmulatorOptions {
  std::string host = "127.0.0.1";
  int port = 1294;                 ///< 0 picks a free port (see control->port)
  FaultSpec faults;
  double time_scale = 1.0;         ///< machine time runs this many times faster than real time
  std::uint64_t seed = 1;          ///< seeds drop= and corrupt=
  std::string version = "1.4.3";   ///< GetDMEVersion; "1.4" or "1.3": error 0501 and the 1.4 scan form
  IppdmeQuirks quirks;
  /// Called once on the emulator thread when the server listens, with
  /// "HOST:PORT" (the bound port). Must not block.
  std::function<void(const std::string& endpoint)> on_ready;
  std::shared_ptr<EmulatorControl> control;  ///< optional
};

/// Serve until `stop` becomes true (checked every 20 ms). Blocking; logs
/// through `log`. An error when the server cannot listen.
drivers::Result<void> run_ippdme_emulator(Machine& machine, const IppdmeEmulatorOptions& options,
                                          std::shared_ptr<spdlog::logger> log, const std::atomic<bool>& stop);

}  // namespace lamina::sim
