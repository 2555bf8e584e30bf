#pragma once
// SimDevice: the in-process simulated machine, a drivers::Device implemented
// directly on a Machine (no wire protocol). For the demo and fast tests.
//
// Every operation is posted to the device's strand and its handler runs there
// later, never inline. Motion takes machine time / time_scale of real time on
// a steady timer; stop() cuts it (Machine::interrupt at the elapsed machine
// time). A move that would leave the envelope or drive the ball into the part,
// and a probe that starts in contact, put the device in alarm until
// clear_alarm() (or home()), as a real controller does. Tables only: the arm
// stream completes with unsupported.

#include <boost/asio/any_io_executor.hpp>
#include <chrono>
#include <memory>
#include <string>

#include "drivers/device.hpp"
#include "sim/machine.hpp"

namespace spdlog {
class logger;
}

namespace lamina::sim {

struct SimDeviceOptions {
  double time_scale = 1.0;                  ///< machine time runs this many times faster than real time
  std::chrono::milliseconds timeout{120000};  ///< real-time bound on each operation
  std::string name = "lamina-sim (in-process)";
  std::shared_ptr<spdlog::logger> logger;   ///< commands and alarms, when set
};

/// Alarm codes of the SimDevice (GRBL's numbers for the same causes).
inline constexpr int k_alarm_soft_limit = 2;     ///< target outside the envelope
inline constexpr int k_alarm_probe_contact = 4;  ///< probe started in contact, or a move would hit the part

class SimDevice : public drivers::Device, public std::enable_shared_from_this<SimDevice> {
public:
  /// The device owns its Machine; operations run on a strand of `executor`.
  static std::shared_ptr<SimDevice> create(boost::asio::any_io_executor executor, std::unique_ptr<Machine> machine,
                                           SimDeviceOptions options = {});
  ~SimDevice() override;

  drivers::DeviceInfo info() const override;
  void open(drivers::Handler<void> done) override;
  void close() override;
  void home(drivers::Handler<drivers::Vec3> done) override;
  void move_to(drivers::Vec3 target, double feed_mm_per_min, drivers::Handler<drivers::Vec3> done) override;
  void probe(drivers::Vec3 target, double feed_mm_per_min, drivers::Handler<drivers::ProbeOutcome> done) override;
  void query_status(drivers::Handler<drivers::DeviceStatus> done) override;
  void stop() override;
  void clear_alarm(drivers::Handler<void> done) override;
  void start_stream(std::function<void(const drivers::ArmSample&)> on_sample, drivers::Handler<void> ended) override;
  void stop_stream() override;

  /// Total machine time so far, s (posted: the handler runs on the strand).
  void machine_time(drivers::Handler<double> done) override;

  struct Impl;

private:
  explicit SimDevice(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace lamina::sim
