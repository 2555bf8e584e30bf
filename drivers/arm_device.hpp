#pragma once
// An articulated digitizer arm behind the Device interface (DESIGN.md 4.6):
// a serial stream of `P <t_ms> <x> <y> <z> <buttons>` lines.
//
// open() opens the port and waits for the first line. start_stream() sends a
// CR LF (lamina-sim's operator starts tracing on the host's first byte, so
// nothing is traced before the host listens; a real arm ignores it) and
// delivers every sample from then on; the buttons of a delivered
// sample are press events (a button held over several samples counts once,
// on the sample where it went down): bit 0 take point, bit 1 end of level.
// The stream ends with an error when no sample arrives for
// `dropout` (timeout), when a timestamp goes backwards (protocol), after
// `max_bad_lines` garbage lines in a row (protocol), or when the port goes
// away (disconnected; the driver then reopens the path until it is back, and
// a new start_stream() works). Motion operations complete with unsupported.

#include <chrono>
#include <memory>
#include <string>

#include <boost/asio/any_io_executor.hpp>
#include <spdlog/logger.h>

#include "drivers/device.hpp"

namespace lamina::drivers {

struct ArmOptions {
  std::string port;
  unsigned baud = 115200;
  std::chrono::milliseconds dropout{200};        ///< no sample for longer: the stream ends
  std::chrono::milliseconds open_timeout{2000};  ///< for the first line after open
  std::chrono::milliseconds reconnect_interval{100};
  int max_bad_lines = 5;                         ///< garbage lines in a row before giving up
};

class ArmDevice final : public Device {
public:
  ArmDevice(boost::asio::any_io_executor executor, ArmOptions options, std::shared_ptr<spdlog::logger> log);
  ~ArmDevice() override;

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

  struct Impl;

private:
  std::shared_ptr<Impl> impl_;
};

}  // namespace lamina::drivers
