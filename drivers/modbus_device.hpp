#pragma once
// A table behind Modbus TCP or Modbus RTU (DESIGN.md section 4.5), on
// libmodbus.
//
// libmodbus is blocking, so every exchange runs on one worker thread owned by
// the device; results are posted to the device's executor. A move or probe is
// this cycle:
//
//   driver                                   table
//     read input status..touch   ------->   alarm? homed? sequence = s0
//     write holding target..mode ------->   (FC16)
//     write holding command = go ------->   (FC6) taken, zeroed, motion starts
//     read input status..touch   ------->   moving ...   (every poll_interval)
//     read input status..touch   ------->   sequence != s0: in position /
//                                            touched (latched X/Y/Z) / missed
//
// Each exchange is bounded by response_timeout and retried `retries` times
// with a doubling backoff; a broken link is reopened on the next attempt. A
// motion command (go, home) whose reply was lost is written again only after
// a status read shows the table did not take it (it is not idempotent). An
// exception reply is not retried: it completes the operation with
// DeviceError::modbus_exception and the code in the message. The envelope is
// checked before any byte is written.

#include <chrono>
#include <memory>
#include <string>

#include <boost/asio/any_io_executor.hpp>
#include <spdlog/logger.h>

#include "drivers/device.hpp"
#include "drivers/envelope.hpp"
#include "drivers/modbus_map.hpp"

namespace lamina::drivers {

enum class ModbusLink { tcp, rtu };

struct ModbusDeviceOptions {
  ModbusLink link = ModbusLink::tcp;
  std::string host = "127.0.0.1";        ///< tcp
  int port = 1502;                       ///< tcp
  std::string serial_device = "/dev/ttyUSB0";  ///< rtu: the port (or a pty link)
  int baud = 115200;                     ///< rtu
  char parity = 'N';                     ///< rtu: 'N', 'E' or 'O'
  int data_bits = 8;                     ///< rtu
  int stop_bits = 1;                     ///< rtu
  int unit = 1;                          ///< slave / unit id
  ModbusRegisterMap map;                 ///< default: DESIGN.md section 4.5
  Envelope envelope{{0, 0, 0}, {300, 300, 200}};  ///< nothing is commanded outside

  std::chrono::milliseconds response_timeout{200};  ///< per exchange
  int retries = 3;                                  ///< extra attempts per exchange
  std::chrono::milliseconds retry_backoff{10};      ///< before the first retry; doubles
  std::chrono::milliseconds poll_interval{2};       ///< status polling while a motion runs
  /// A move may take (distance / feed) * motion_timeout_factor + motion_timeout_slack.
  double motion_timeout_factor = 3.0;
  std::chrono::milliseconds motion_timeout_slack{5000};
  std::chrono::milliseconds home_timeout{120000};
};

class ModbusDevice final : public Device {
public:
  ModbusDevice(boost::asio::any_io_executor executor, ModbusDeviceOptions options,
               std::shared_ptr<spdlog::logger> log);
  ~ModbusDevice() override;  ///< closes and joins the worker
  ModbusDevice(const ModbusDevice&) = delete;
  ModbusDevice& operator=(const ModbusDevice&) = delete;

  DeviceInfo info() const override;
  void open(Handler<void> done) override;
  void close() override;
  void home(Handler<Vec3> done) override;
  void move_to(Vec3 target, double feed_mm_per_min, Handler<Vec3> done) override;
  void probe(Vec3 target, double feed_mm_per_min, Handler<ProbeOutcome> done) override;
  /// While a motion runs, answers from the last status read by its polling.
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
