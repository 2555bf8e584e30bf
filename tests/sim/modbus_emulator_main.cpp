// lamina-modbus-emulator: the Modbus emulator alone, for scenario tests that
// need a server process before (or beside) lamina-sim's own --protocol
// modbus-tcp|modbus-rtu. The part is a sphere of radius 25 mm with its bottom
// centre at (150, 150, 0); the stylus ball has radius 1 mm.
//
//   lamina-modbus-emulator (--listen HOST:PORT | --pty LINK) [--unit N]
//                          [--time-scale K] [--fault SPEC] [--noise SIGMA]
//
// Prints "ready <endpoint>" on stdout once the link is up; runs until SIGINT
// or SIGTERM.

#include <atomic>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <stdexcept>
#include <string>
#include <string_view>

#include <spdlog/sinks/stdout_sinks.h>
#include <spdlog/spdlog.h>

#include "sim/fault_spec.hpp"
#include "sim/machine.hpp"
#include "sim/modbus_emulator.hpp"
#include "sim/part.hpp"

namespace {

std::atomic<bool> g_stop{false};  // set from the signal handler only

extern "C" void on_signal(int) { g_stop = true; }

int usage() {
  std::fputs("usage: lamina-modbus-emulator (--listen HOST:PORT | --pty LINK) [--unit N] [--time-scale K]\n"
             "                              [--fault SPEC] [--noise SIGMA]\n",
             stderr);
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  using namespace lamina;
  sim::ModbusEmulatorOptions options;
  sim::MachineOptions machine_options;
  machine_options.stylus_radius_mm = 1.0;
  bool have_link = false;
  try {
    for (int i = 1; i < argc; ++i) {
      const std::string_view arg = argv[i];
      auto next = [&]() -> std::string {
        if (i + 1 >= argc) throw std::invalid_argument(std::string(arg) + " needs a value");
        return argv[++i];
      };
      if (arg == "--listen") {
        const std::string v = next();
        const auto colon = v.rfind(':');
        if (colon == std::string::npos) throw std::invalid_argument("--listen takes HOST:PORT");
        options.transport = sim::ModbusTransport::tcp;
        options.host = v.substr(0, colon);
        options.port = std::stoi(v.substr(colon + 1));
        have_link = true;
      } else if (arg == "--pty") {
        options.transport = sim::ModbusTransport::rtu;
        options.pty_link = next();
        have_link = true;
      } else if (arg == "--unit") {
        options.unit = std::stoi(next());
      } else if (arg == "--time-scale") {
        options.time_scale = std::stod(next());
      } else if (arg == "--noise") {
        machine_options.noise_sigma_mm = std::stod(next());
      } else if (arg == "--fault") {
        options.faults = sim::parse_fault_spec(next());
      } else {
        return usage();
      }
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "lamina-modbus-emulator: %s\n", e.what());
    return 2;
  }
  if (!have_link) return usage();

  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);
  auto log = std::make_shared<spdlog::logger>("modbus-emulator", std::make_shared<spdlog::sinks::stderr_sink_mt>());
  log->set_level(std::getenv("LAMINA_DEBUG") ? spdlog::level::debug : spdlog::level::warn);

  sim::PartOptions part_options;
  part_options.place = drivers::Vec3{150, 150, 0};
  sim::Machine machine(sim::Part::load("sphere:25", part_options), machine_options);
  options.on_ready = [](const std::string& endpoint) {
    std::printf("ready %s\n", endpoint.c_str());
    std::fflush(stdout);
  };
  auto r = sim::run_modbus_emulator(machine, options, log, g_stop);
  if (!r) {
    std::fprintf(stderr, "lamina-modbus-emulator: %s\n", r.error().message.c_str());
    return 1;
  }
  return 0;
}
