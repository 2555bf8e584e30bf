#pragma once
// The one interface every machine sits behind (after ros2_control's
// hardware_interface): a clear lifecycle
//
//     open ──► home ──► { move_to | probe | query_status }* ──► close
//                 ▲              │ fault / alarm
//                 └─ clear_alarm ◄┘          stop() at any time
//
// Operations are asynchronous: the call returns at once and the handler runs
// later on the device's own executor (never inline from the initiating call).
// Every operation is bounded by a timeout that the driver's options set; its
// handler receives a value or an Error (DeviceError codes), never an
// exception. One motion operation at a time: a second one while the first is
// pending completes with DeviceError::busy.
//
// Scanning probes add one optional operation, scan_contour(): a device that
// cannot scan keeps the default (can_scan_contours() false, unsupported).
//
// Blocking callers (the scan session thread) use drivers/sync.hpp.

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "drivers/errors.hpp"
#include "drivers/result.hpp"

namespace lamina::drivers {

/// A point or displacement in machine coordinates, millimetres.
struct Vec3 {
  double x = 0, y = 0, z = 0;
  friend bool operator==(const Vec3&, const Vec3&) = default;
};

enum class MachineKind { table, arm };

enum class DeviceState {
  disconnected,  ///< not open, or the link is gone
  idle,          ///< ready for a command
  homing,
  moving,
  probing,
  hold,          ///< feed hold (motion paused, resumable)
  alarm,         ///< needs clear_alarm()
};
const char* to_string(DeviceState s) noexcept;

struct DeviceStatus {
  DeviceState state = DeviceState::disconnected;
  Vec3 position;          ///< current machine position, mm
  bool homed = false;
  int alarm_code = 0;     ///< device-specific alarm number, 0 when none
  std::string detail;     ///< human-readable extra (alarm meaning, last error)
};

/// Outcome of a probe move toward a target.
struct ProbeOutcome {
  bool touched = false;   ///< false: reached the target without contact (a miss)
  Vec3 position;          ///< stylus ball centre at trigger, or where the move ended on a miss
};

/// One sample of an articulated arm's stream (DESIGN.md section 4.6).
struct ArmSample {
  double t_ms = 0;        ///< device timestamp, ms
  Vec3 position;          ///< stylus ball centre, mm
  std::uint32_t buttons = 0;  ///< bit 0: take point, bit 1: end of level
};

/// One unknown-contour scan (scanning probes, DESIGN.md section 4.8): from a
/// point of the part, the stylus follows the part's section by a plane,
/// keeping contact, once around back to its start.
struct ContourScanRequest {
  Vec3 start;                ///< ball centre where a touch met the contour, mm
  Vec3 start_normal;         ///< unit, in the plane: the surface's side of the stylus there (out of the material)
  Vec3 plane_normal;         ///< unit normal of the scanning plane (the level's)
  Vec3 direction;            ///< unit, in the plane: which way round to go first
  double step_mm = 1.0;      ///< mean distance between the reported points
  double feed_mm_per_min = 600;   ///< scanning speed
  double max_length_mm = 5000;    ///< the contour is not expected to be longer: bounds the operation's time
};

/// One point of a contour scan.
struct ScanPoint {
  Vec3 position;             ///< ball centre, mm
  Vec3 normal;               ///< unit surface normal the probe measured there (toward the stylus)
};

struct DeviceInfo {
  std::string name;       ///< e.g. "grbl 1.1h on /dev/ttyUSB0"
  MachineKind kind = MachineKind::table;
};

template <class T>
using Handler = std::function<void(Result<T>)>;

class Device {
public:
  virtual ~Device() = default;

  virtual DeviceInfo info() const = 0;

  /// Connect and run the device's start-up handshake.
  virtual void open(Handler<void> done) = 0;
  /// Disconnect; pending operations complete with DeviceError::stopped. Idempotent.
  virtual void close() = 0;

  /// Run the homing cycle; yields the position after homing.
  virtual void home(Handler<Vec3> done) = 0;
  /// Rapid or feed move to an absolute target; yields the position reached.
  virtual void move_to(Vec3 target, double feed_mm_per_min, Handler<Vec3> done) = 0;
  /// Probe move toward target, stopping on touch. A miss is not an error.
  virtual void probe(Vec3 target, double feed_mm_per_min, Handler<ProbeOutcome> done) = 0;
  virtual void query_status(Handler<DeviceStatus> done) = 0;
  /// Stop motion now (feed hold / reset). Pending motion completes with DeviceError::stopped.
  virtual void stop() = 0;
  /// Leave the alarm state once the operator has removed its cause.
  virtual void clear_alarm(Handler<void> done) = 0;

  /// Arms only: deliver samples as they arrive until stop_stream() or an error,
  /// which ends the stream through `ended`. Tables complete `ended` with
  /// DeviceError::unsupported.
  virtual void start_stream(std::function<void(const ArmSample&)> on_sample, Handler<void> ended) = 0;
  virtual void stop_stream() = 0;

  /// Scanning probes (optional): whether scan_contour() can be asked for.
  virtual bool can_scan_contours() const { return false; }
  /// One unknown-contour scan; yields the points in scan order, the start
  /// first, ending back near it. A motion operation. The default completes
  /// with DeviceError::unsupported (through query_status, so never inline).
  virtual void scan_contour(const ContourScanRequest& request, Handler<std::vector<ScanPoint>> done);
  /// The machine's own clock, s since it started, for a device that keeps
  /// one (a simulated machine, whose time may run faster than real time or
  /// not wait at all). A real machine's time is the wall clock's: such a
  /// driver keeps this default, which answers unsupported at once (the one
  /// operation allowed to complete inline), and the caller measures wall time.
  virtual void machine_time(Handler<double> done);
};

}  // namespace lamina::drivers
