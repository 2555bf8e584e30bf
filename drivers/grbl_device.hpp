#pragma once
// A GRBL 1.1 table behind the Device interface (DESIGN.md section 4.4).
//
//   open:   ^X ──► banner ──► G21 G90 ──ok──► ready
//                                  └─error:9 (alarm lock)─► $X (if allowed) ──► G21 G90
//   move:   G0|G1 X Y Z [F] ; G4 P0   (the dwell's "ok" means the motion is done)
//   probe:  G38.3 X Y Z F  ──► [PRB:x,y,z:1|0] ok   (no alarm on a miss: a miss is a miss)
//   stop:   ! (feed hold) ──► Hold ──► ^X (position kept) ──► banner ──► G21 G90
//
// Lines are streamed with character counting against GRBL's 128-byte receive
// buffer; '?' is polled while motion runs. error:N is `rejected` (or `alarm`
// for error:9) with GRBL's meaning; ALARM:N is `alarm` (ALARM:4, probe
// already in contact, is `probe_in_contact`). Every target is checked against
// the envelope before a byte is sent. A timeout or garbage on the line fails
// the operation and resynchronises with a soft reset. When the port vanishes
// the pending operation fails with `disconnected`, and the driver reopens the
// path until it is back, then runs the start-up handshake again.

#include <chrono>
#include <memory>
#include <string>

#include <boost/asio/any_io_executor.hpp>
#include <spdlog/logger.h>

#include "drivers/device.hpp"
#include "drivers/envelope.hpp"

namespace lamina::drivers {

struct GrblOptions {
  std::string port;                      ///< device path or symlink
  unsigned baud = 115200;
  Envelope envelope{{0, 0, 0}, {300, 300, 200}};
  bool allow_unlock = true;              ///< clear GRBL's start-up alarm lock with $X (else home() must)
  double rapid_feed_mm_per_min = 6000;   ///< for motion timeouts of G0 moves
  std::chrono::milliseconds handshake_timeout{3000};
  std::chrono::milliseconds reply_timeout{1000};        ///< a non-motion command's reply
  std::chrono::milliseconds motion_margin{2000};        ///< added to twice the nominal motion time
  std::chrono::milliseconds homing_timeout{60000};
  std::chrono::milliseconds status_poll{50};
  std::chrono::milliseconds reconnect_interval{100};
};

class GrblDevice final : public Device {
public:
  GrblDevice(boost::asio::any_io_executor executor, GrblOptions options, std::shared_ptr<spdlog::logger> log);
  ~GrblDevice() override;

  DeviceInfo info() const override;
  void open(Handler<void> done) override;
  void close() override;
  void home(Handler<Vec3> done) override;
  void move_to(Vec3 target, double feed_mm_per_min, Handler<Vec3> done) override;
  void probe(Vec3 target, double feed_mm_per_min, Handler<ProbeOutcome> done) override;
  void query_status(Handler<DeviceStatus> done) override;
  void stop() override;
  void clear_alarm(Handler<void> done) override;
  void start_stream(std::function<void(const ArmSample&)> on_sample, Handler<void> ended) override;
  void stop_stream() override;

  /// GRBL's feed hold ('!') and cycle start ('~'): pause and resume the motion in progress.
  void feed_hold();
  void resume();

  struct Impl;

private:
  std::shared_ptr<Impl> impl_;
};

}  // namespace lamina::drivers
