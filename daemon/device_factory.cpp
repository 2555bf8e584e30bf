#include "daemon/device_factory.hpp"

#include <spdlog/logger.h>

#include "drivers/arm_device.hpp"
#include "drivers/envelope_guard.hpp"
#include "drivers/grbl_device.hpp"
#include "drivers/ippdme_device.hpp"
#include "drivers/modbus_device.hpp"
#include "sim/fault_spec.hpp"
#include "sim/machine.hpp"
#include "sim/part.hpp"
#include "sim/sim_device.hpp"

namespace lamina::daemon {

namespace {

std::shared_ptr<drivers::Device> make_sim(const Config& config, boost::asio::any_io_executor executor,
                                          std::shared_ptr<spdlog::logger> log) {
  sim::FaultSpec faults;
  try {
    faults = sim::parse_fault_spec(config.sim.faults);
  } catch (const sim::FaultSpecError& e) {
    throw DeviceSetupError(config.source.string() + ": sim.faults: " + e.what());
  }
  std::shared_ptr<const sim::Part> part;
  try {
    part = sim::Part::load(config.sim.object, sim::PartOptions{config.sim.scale, config.sim.place, false, log});
  } catch (const std::exception& e) {
    throw DeviceSetupError(config.source.string() + ":" + std::to_string(config.sim.object_line) +
                           ": sim.object: " + e.what());
  }
  sim::MachineOptions machine;
  machine.envelope = config.machine.envelope;
  machine.stylus_radius_mm = config.probe.stylus_radius;
  machine.noise_sigma_mm = config.sim.noise;
  machine.seed = config.sim.seed;
  machine.rapid_feed_mm_per_min = std::max(machine.rapid_feed_mm_per_min, config.machine.travel_feed_mm_per_min);
  machine.max_feed_mm_per_min = std::max(machine.max_feed_mm_per_min, config.machine.travel_feed_mm_per_min);
  machine.missed_touch_probability = faults.miss_probability;
  machine.false_touch_probability = faults.false_touch_probability;
  machine.home_position = {config.machine.envelope.min.x, config.machine.envelope.min.y,
                           config.machine.envelope.max.z};
  sim::SimDeviceOptions options;
  options.time_scale = config.sim.time_scale;
  options.timeout = std::chrono::milliseconds(static_cast<long>(config.machine.timeout_s * 1000));
  options.logger = log;
  return sim::SimDevice::create(executor, std::make_unique<sim::Machine>(part, machine), options);
}

std::shared_ptr<drivers::Device> make_driver(const Config& config, boost::asio::any_io_executor executor,
                                             std::shared_ptr<spdlog::logger> log) {
  switch (config.machine.driver) {
    case DriverKind::sim:
      if (config.machine.kind == drivers::MachineKind::arm)
        throw DeviceSetupError(config.source.string() +
                               ": machine.kind = \"arm\" with driver = \"sim\": the simulated arm runs as its own "
                               "process; start `lamina-sim --protocol arm --pty LINK` and use driver = \"arm\"");
      return make_sim(config, executor, log);
    case DriverKind::grbl: {
      drivers::GrblOptions options;
      options.port = config.machine.serial.device;
      options.baud = config.machine.serial.baud;
      options.envelope = config.machine.envelope;
      options.rapid_feed_mm_per_min = config.machine.travel_feed_mm_per_min;
      return std::make_shared<drivers::GrblDevice>(executor, options, log);
    }
    case DriverKind::modbus: {
      drivers::ModbusDeviceOptions options;
      options.link = config.machine.modbus.transport == ModbusTransport::tcp ? drivers::ModbusLink::tcp
                                                                             : drivers::ModbusLink::rtu;
      options.host = config.machine.modbus.host;
      options.port = config.machine.modbus.port;
      options.serial_device = config.machine.serial.device;
      options.baud = static_cast<int>(config.machine.serial.baud);
      options.parity = config.machine.serial.parity;
      options.data_bits = static_cast<int>(config.machine.serial.data_bits);
      options.stop_bits = static_cast<int>(config.machine.serial.stop_bits);
      options.unit = config.machine.modbus.unit;
      options.envelope = config.machine.envelope;
      const auto& r = config.machine.modbus.registers;
      options.map.target_x = r.target_x;
      options.map.target_y = r.target_y;
      options.map.target_z = r.target_z;
      options.map.feed = r.feed;
      options.map.mode = r.mode;
      options.map.command = r.command;
      options.map.status = r.status;
      options.map.alarm_code = r.alarm_code;
      options.map.sequence = r.move_sequence;
      options.map.actual_x = r.actual_x;
      options.map.actual_y = r.actual_y;
      options.map.actual_z = r.actual_z;
      options.map.touch_x = r.touch_x;
      options.map.touch_y = r.touch_y;
      options.map.touch_z = r.touch_z;
      options.map.units_per_mm = r.counts_per_mm;
      options.map.feed_scale = r.feed_counts_per_mm_per_min;
      return std::make_shared<drivers::ModbusDevice>(executor, options, log);
    }
    case DriverKind::ippdme: {
      drivers::IppdmeOptions options;
      const auto& d = config.machine.ippdme;
      options.host = d.host;
      options.port = d.port;
      options.tool = d.tool;
      options.envelope = config.machine.envelope;
      options.stylus_radius_mm = config.probe.stylus_radius;
      options.approach_mm = config.probe.approach;
      options.search_mm = config.probe.search;
      options.retract_mm = config.probe.retract;
      options.touch_feed_mm_per_min = config.probe.touch_feed_mm_per_min;
      options.travel_feed_mm_per_min = config.machine.travel_feed_mm_per_min;
      const auto ms = [](double s) { return std::chrono::milliseconds(static_cast<long>(s * 1000)); };
      options.connect_timeout = ms(d.connect_timeout_s);
      options.reply_timeout = ms(d.reply_timeout_s);
      options.motion_margin = ms(config.machine.timeout_s);
      return std::make_shared<drivers::IppdmeDevice>(executor, options, log);
    }
    case DriverKind::arm: {
      drivers::ArmOptions options;
      options.port = config.machine.serial.device;
      options.baud = config.machine.serial.baud;
      // The first line may take the machine timeout; a stream quiet for a
      // second (100 samples) is a dropout, a blip of a loaded host is not.
      options.open_timeout = std::chrono::milliseconds(static_cast<long>(config.machine.timeout_s * 1000));
      options.dropout = std::chrono::milliseconds(1000);
      return std::make_shared<drivers::ArmDevice>(executor, options, log);
    }
  }
  throw DeviceSetupError("unknown machine.driver");
}

}  // namespace

protocol::DeviceSummary device_summary(const Config& config, const drivers::DeviceInfo& info) {
  protocol::DeviceSummary device;
  device.kind = config.machine.kind == drivers::MachineKind::arm ? "arm" : "table";
  device.driver = to_string(config.machine.driver);
  switch (config.machine.driver) {
    case DriverKind::sim: device.endpoint = "in-process"; break;
    case DriverKind::grbl:
    case DriverKind::arm: device.endpoint = config.machine.serial.device; break;
    case DriverKind::modbus:
      device.endpoint = config.machine.modbus.transport == ModbusTransport::tcp
                            ? "tcp:" + config.machine.modbus.host + ":" + std::to_string(config.machine.modbus.port)
                            : "rtu:" + config.machine.serial.device;
      break;
    case DriverKind::ippdme:
      device.endpoint = "tcp:" + config.machine.ippdme.host + ":" + std::to_string(config.machine.ippdme.port);
      break;
  }
  device.name = info.name;
  return device;
}

std::shared_ptr<drivers::Device> make_device(const Config& config, boost::asio::any_io_executor executor,
                                             std::shared_ptr<spdlog::logger> log) {
  // Every driver behind the envelope guard: no move or probe outside the
  // envelope reaches a driver, whatever its own checks.
  return std::make_shared<drivers::EnvelopeGuard>(make_driver(config, executor, std::move(log)),
                                                  config.machine.envelope);
}

}  // namespace lamina::daemon
