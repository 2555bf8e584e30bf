#pragma once
// Runs sim::run_modbus_emulator on its own thread for a test or a benchmark:
// a sphere of radius 25 mm with its bottom centre at (150, 150, 0), so its
// centre is (150, 150, 25), probed with a 1 mm stylus ball.

#include <atomic>
#include <chrono>
#include <memory>
#include <optional>
#include <string>
#include <thread>

#include <spdlog/sinks/stdout_sinks.h>
#include <spdlog/spdlog.h>

#include "sim/machine.hpp"
#include "sim/modbus_emulator.hpp"
#include "sim/part.hpp"

namespace lamina::test {

inline constexpr drivers::Vec3 k_sphere_centre{150, 150, 25};
inline constexpr double k_sphere_radius_mm = 25;
inline constexpr double k_stylus_radius_mm = 1;

inline std::shared_ptr<spdlog::logger> quiet_logger(const std::string& name) {
  auto log = std::make_shared<spdlog::logger>(name, std::make_shared<spdlog::sinks::stderr_sink_mt>());
  log->set_level(std::getenv("LAMINA_TEST_DEBUG") ? spdlog::level::debug : spdlog::level::warn);
  return log;
}

inline std::shared_ptr<const sim::Part> sphere_part() {
  static const auto part = [] {
    sim::PartOptions options;
    options.place = drivers::Vec3{150, 150, 0};
    return sim::Part::load("sphere:25", options);
  }();
  return part;
}

class EmulatorThread {
public:
  explicit EmulatorThread(sim::ModbusEmulatorOptions options, sim::MachineOptions machine_options = default_machine())
      : machine_(sphere_part(), machine_options), options_(std::move(options)) {
    control_ = std::make_shared<sim::ModbusEmulatorControl>();
    options_.control = control_;
    thread_ = std::thread([this] {
      auto r = sim::run_modbus_emulator(machine_, options_, quiet_logger("modbus-emulator"), stop_);
      if (!r) error_ = r.error().message;
      finished_ = true;
    });
    const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(10);
    while (!control_->listening && !finished_ && std::chrono::steady_clock::now() < until) {
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
  }
  ~EmulatorThread() {
    stop_ = true;
    thread_.join();
  }
  EmulatorThread(const EmulatorThread&) = delete;
  EmulatorThread& operator=(const EmulatorThread&) = delete;

  static sim::MachineOptions default_machine() {
    sim::MachineOptions m;
    m.stylus_radius_mm = k_stylus_radius_mm;
    m.envelope = {{-100, -100, 0}, {300, 300, 200}};
    return m;
  }

  bool up() const { return control_->listening && !finished_; }
  int port() const { return control_->port; }
  sim::ModbusEmulatorControl& control() { return *control_; }
  const std::optional<std::string>& error() const { return error_; }

private:
  sim::Machine machine_;
  sim::ModbusEmulatorOptions options_;
  std::shared_ptr<sim::ModbusEmulatorControl> control_;
  std::atomic<bool> stop_{false};
  std::atomic<bool> finished_{false};
  std::optional<std::string> error_;
  std::thread thread_;
};

}  // namespace lamina::test
