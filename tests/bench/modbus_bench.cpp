// The Modbus driver's own cost per probe cycle (status read, target write, go,
// status polls until the sequence number moves), over loopback TCP and over
// a pty (RTU framing, CRC), against the in-process emulator.
//
// The emulator runs machine time 10^6 times faster than real time, so the
// 9 mm probe move (0.9 s of machine time at 600 mm/min) takes about 1 us of
// wall time: what is measured is the driver plus the emulator's reply, i.e.
// an upper bound on the driver's overhead. A real RTU line adds its byte
// time (about 4 ms per status read at 115200 baud); a pty has none.
//
//   ./build/release/tests/bench/bench_modbus

#include <benchmark/benchmark.h>

#include <boost/asio/executor_work_guard.hpp>
#include <boost/asio/io_context.hpp>

#include <chrono>
#include <memory>
#include <stdexcept>
#include <string>
#include <thread>
#include <unistd.h>

#include "drivers/modbus_device.hpp"
#include "drivers/sync.hpp"
#include "tests/sim/modbus_emulator_fixture.hpp"

namespace {

using namespace lamina;

struct BenchRig {
  explicit BenchRig(bool rtu) {
    sim::ModbusEmulatorOptions e;
    e.time_scale = 1e6;
    drivers::ModbusDeviceOptions d;
    d.response_timeout = std::chrono::milliseconds(500);
    if (rtu) {
      const std::string link = "/tmp/lamina-modbus-bench-" + std::to_string(::getpid());
      e.transport = sim::ModbusTransport::rtu;
      e.pty_link = link;
      d.link = drivers::ModbusLink::rtu;
      d.serial_device = link;
    } else {
      e.port = 0;
    }
    emulator = std::make_unique<test::EmulatorThread>(e);
    if (!emulator->up()) throw std::runtime_error("emulator did not start");
    d.port = emulator->port();
    io_thread = std::thread([this] { io.run(); });
    device = std::make_unique<drivers::ModbusDevice>(io.get_executor(), d, test::quiet_logger("bench"));
    check(drivers::wait<void>([&](auto h) { device->open(h); }));
    check(drivers::wait<drivers::Vec3>([&](auto h) { device->home(h); }));
    check(drivers::wait<drivers::Vec3>([&](auto h) { device->move_to({150, 150, 60}, 6000, h); }));
  }
  ~BenchRig() {
    device.reset();
    work.reset();
    io.stop();
    io_thread.join();
  }
  template <class R>
  static void check(const R& r) {
    if (!r) throw std::runtime_error(r.error().message);
  }

  std::unique_ptr<test::EmulatorThread> emulator;
  boost::asio::io_context io;
  boost::asio::executor_work_guard<boost::asio::io_context::executor_type> work{io.get_executor()};
  std::thread io_thread;
  std::unique_ptr<drivers::ModbusDevice> device;
};

void probe_cycles(benchmark::State& state, bool rtu) {
  BenchRig rig(rtu);
  const auto requests0 = rig.emulator->control().requests.load();
  std::int64_t probes = 0;
  for (auto _ : state) {
    const auto t0 = std::chrono::steady_clock::now();
    auto hit = drivers::wait<drivers::ProbeOutcome>([&](auto h) { rig.device->probe({150, 150, 40}, 600, h); });
    const auto t1 = std::chrono::steady_clock::now();
    if (!hit || !hit->touched) {
      state.SkipWithError(hit ? "no touch" : hit.error().message.c_str());
      break;
    }
    ++probes;
    state.SetIterationTime(std::chrono::duration<double>(t1 - t0).count());
    auto back = drivers::wait<drivers::Vec3>([&](auto h) { rig.device->move_to({150, 150, 60}, 6000, h); });
    if (!back) {
      state.SkipWithError(back.error().message.c_str());
      break;
    }
  }
  const double requests = static_cast<double>(rig.emulator->control().requests.load() - requests0);
  // Two motions per iteration (probe, retract): half the requests are the probe's.
  state.counters["requests_per_probe"] = probes > 0 ? requests / (2.0 * static_cast<double>(probes)) : 0;
}

void BM_ProbeCycleTcp(benchmark::State& state) { probe_cycles(state, false); }
void BM_ProbeCyclePty(benchmark::State& state) { probe_cycles(state, true); }

BENCHMARK(BM_ProbeCycleTcp)->UseManualTime()->Unit(benchmark::kMicrosecond)->MinTime(1.0);
BENCHMARK(BM_ProbeCyclePty)->UseManualTime()->Unit(benchmark::kMicrosecond)->MinTime(1.0);

}  // namespace
