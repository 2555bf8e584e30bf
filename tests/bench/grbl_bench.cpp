// The GRBL driver's own overhead per probe cycle over a real pty, against the
// sim's machine time for the same cycle. The emulator runs machine time a
// million times faster than real time, so what the clock measures is the
// driver, the pty round trips and the emulator's parsing: the cost Lamina
// adds on top of the machine's motion. Target: under 1 ms per cycle.
//
//   ./build/release/tests/bench/bench_grbl
#include <benchmark/benchmark.h>

#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <future>
#include <thread>

#include <boost/asio/executor_work_guard.hpp>
#include <boost/asio/io_context.hpp>
#include <spdlog/sinks/null_sink.h>

#include "drivers/grbl_device.hpp"
#include "drivers/sync.hpp"
#include "sim/grbl_emulator.hpp"
#include "sim/part.hpp"

namespace {

using namespace lamina;

std::shared_ptr<spdlog::logger> quiet() {
  return std::make_shared<spdlog::logger>("bench", std::make_shared<spdlog::sinks::null_sink_mt>());
}

void BM_GrblProbeCycle(benchmark::State& state) {
  const std::string link = std::filesystem::temp_directory_path() / ("lamina-bench-grbl-" + std::to_string(::getpid()));
  sim::PartOptions po;
  po.place = sim::Vec3{150, 150, 0};
  sim::MachineOptions mo;
  mo.require_homing = false;
  sim::Machine machine(sim::Part::load("sphere:25", po), mo);
  sim::GrblEmulatorOptions eo;
  eo.pty_link = link;
  eo.time_scale = 1e6;
  std::promise<void> ready;
  eo.on_ready = [&ready](const std::string&) { ready.set_value(); };
  std::atomic<bool> stop{false};
  std::thread emulator([&] { (void)sim::run_grbl_emulator(machine, eo, quiet(), stop); });
  ready.get_future().wait();

  boost::asio::io_context io;
  auto guard = boost::asio::make_work_guard(io);
  std::thread io_thread([&] { io.run(); });
  drivers::GrblOptions o;
  o.port = link;
  o.status_poll = std::chrono::milliseconds(1000);  // no polling needed when motion takes no time
  drivers::GrblDevice device(io.get_executor(), o, quiet());
  auto opened = drivers::wait<void>([&](auto h) { device.open(h); });
  if (!opened) state.SkipWithError(opened.error().message.c_str());
  auto moved = drivers::wait<drivers::Vec3>([&](auto h) { device.move_to({150, 150, 60}, 0, h); });
  if (!moved) state.SkipWithError(moved.error().message.c_str());

  double machine_s = 0;
  std::size_t cycles = 0;
  const double before = machine.machine_time_s();
  for (auto _ : state) {
    auto hit = drivers::wait<drivers::ProbeOutcome>([&](auto h) { device.probe({150, 150, 40}, 600, h); });
    if (!hit || !hit->touched) {
      state.SkipWithError("probe failed");
      break;
    }
    auto back = drivers::wait<drivers::Vec3>([&](auto h) { device.move_to({150, 150, 60}, 0, h); });
    if (!back) {
      state.SkipWithError(back.error().message.c_str());
      break;
    }
    ++cycles;
  }
  machine_s = machine.machine_time_s() - before;  // read after the loop: the emulator thread is idle now
  state.counters["machine_ms_per_cycle"] = cycles ? 1000 * machine_s / static_cast<double>(cycles) : 0;
  state.SetItemsProcessed(static_cast<std::int64_t>(cycles));

  device.close();
  guard.reset();
  io_thread.join();
  stop = true;
  emulator.join();
}
BENCHMARK(BM_GrblProbeCycle)->Unit(benchmark::kMicrosecond)->UseRealTime()->MinTime(2.0);

}  // namespace
