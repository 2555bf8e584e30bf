// The arm driver over a real pty: against lamina-sim's arm emulator, and
// against hand-written lines for the cases the operator never produces.
#include "drivers/arm_device.hpp"

#include <unistd.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <future>
#include <mutex>
#include <thread>

#include <boost/asio/executor_work_guard.hpp>
#include <boost/asio/io_context.hpp>
#include <gtest/gtest.h>
#include <spdlog/sinks/null_sink.h>

#include "drivers/arm_parser.hpp"
#include "sim/arm_emulator.hpp"
#include "sim/part.hpp"
#include "sim/pty.hpp"

namespace lamina::drivers {
namespace {

using namespace std::chrono_literals;

std::shared_ptr<spdlog::logger> quiet() {
  return std::make_shared<spdlog::logger>("arm-test", std::make_shared<spdlog::sinks::null_sink_mt>());
}

std::string temp_link() {
  static int counter = 0;
  return (std::filesystem::temp_directory_path() /
          ("lamina-armdev-" + std::to_string(::getpid()) + "-" + std::to_string(counter++)))
      .string();
}

class ArmSim {
public:
  /// `faults_on` false: the faults wait until the test sets
  /// control->faults_enabled (so a slow start cannot meet them first).
  explicit ArmSim(const std::string& faults, double from, double to, double step, bool faults_on = true) {
    control->faults_enabled = faults_on;
    link_ = temp_link();
    sim::PartOptions po;
    po.place = sim::Vec3{150, 150, 0};
    sim::MachineOptions mo;
    mo.require_homing = false;
    machine_ = std::make_unique<sim::Machine>(sim::Part::load("sphere:25", po), mo);
    options_.pty_link = link_;
    options_.from_z_mm = from;
    options_.to_z_mm = to;
    options_.step_z_mm = step;
    options_.time_scale = 10;
    options_.hand_speed_mm_per_s = 100;  // 1 mm per sample: presses every other sample
    options_.faults = sim::parse_fault_spec(faults);
    options_.control = control;
    std::promise<void> ready;
    auto f = ready.get_future();
    options_.on_ready = [&ready](const std::string&) { ready.set_value(); };
    thread_ = std::thread([this] { (void)sim::run_arm_emulator(*machine_, options_, quiet(), stop_); });
    if (f.wait_for(10s) != std::future_status::ready) ADD_FAILURE() << "arm emulator did not come up";
  }
  ~ArmSim() {
    stop_ = true;
    thread_.join();
  }
  const std::string& link() const { return link_; }
  std::shared_ptr<sim::EmulatorControl> control = std::make_shared<sim::EmulatorControl>();

private:
  std::string link_;
  std::unique_ptr<sim::Machine> machine_;
  sim::ArmEmulatorOptions options_;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

/// The driver on its own thread, collecting one stream.
class Driver {
public:
  explicit Driver(const std::string& port, std::chrono::milliseconds dropout = 200ms) {
    ArmOptions o;
    o.port = port;
    o.dropout = dropout;
    device = std::make_unique<ArmDevice>(io_.get_executor(), o, quiet());
    thread_ = std::thread([this] { io_.run(); });
  }
  ~Driver() {
    device->close();
    device.reset();
    guard_.reset();
    thread_.join();
  }
  Result<void> open() {
    std::promise<Result<void>> p;
    auto f = p.get_future();
    device->open([&p](Result<void> r) { p.set_value(r); });
    if (f.wait_for(5s) != std::future_status::ready) return make_error(DeviceError::timeout, "test bound");
    return f.get();
  }
  /// Stream until it ends or `bound` passes; yields how it ended.
  std::optional<Result<void>> stream(std::chrono::milliseconds bound, std::function<bool(const ArmSample&)> until = {}) {
    auto p = std::make_shared<std::promise<Result<void>>>();
    auto f = p->get_future();
    device->start_stream(
        [this, until](const ArmSample& s) {
          std::lock_guard lock(mutex);
          samples.push_back(s);
          if (until && until(s)) device->stop_stream();
        },
        [p](Result<void> r) { p->set_value(r); });
    if (f.wait_for(bound) != std::future_status::ready) {
      device->stop_stream();
      f.wait_for(2s);
      return std::nullopt;
    }
    return f.get();
  }
  std::unique_ptr<ArmDevice> device;
  std::mutex mutex;
  std::vector<ArmSample> samples;

private:
  boost::asio::io_context io_;
  boost::asio::executor_work_guard<boost::asio::io_context::executor_type> guard_{io_.get_executor()};
  std::thread thread_;
};

TEST(ArmDevice, StreamsTheOperatorsTraceWithButtonEvents) {
  ArmSim sim("", 10, 40, 15);
  Driver d(sim.link());
  ASSERT_TRUE(d.open());
  int levels = 0;
  auto ended = d.stream(30s, [&levels](const ArmSample& s) { return (levels += (s.buttons & arm::k_button_end_of_level) != 0) == 3; });
  ASSERT_TRUE(ended.has_value()) << "the three levels did not arrive";
  ASSERT_TRUE(*ended) << ended->error().message;
  std::lock_guard lock(d.mutex);
  int take = 0;
  for (const auto& s : d.samples)
    if (s.buttons & arm::k_button_take_point) {
      ++take;
      EXPECT_NEAR(std::hypot(s.position.x - 150, s.position.y - 150, s.position.z - 25), 26, 0.1);
    }
  EXPECT_GT(take, 150);
  EXPECT_EQ(levels, 3);
  auto hit = std::make_shared<std::promise<Result<ProbeOutcome>>>();
  d.device->probe({1, 1, 1}, 100, [hit](Result<ProbeOutcome> r) { hit->set_value(r); });
  auto r = hit->get_future().get();
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, DeviceError::unsupported);
}

TEST(ArmDevice, ADropoutEndsTheStreamAndTheStreamResumesAfterwards) {
  ArmSim sim("silence-after=600", 10, 10, 1);
  Driver d(sim.link(), 150ms);
  ASSERT_TRUE(d.open());
  const auto started = std::chrono::steady_clock::now();
  auto ended = d.stream(10s);
  ASSERT_TRUE(ended.has_value());
  ASSERT_FALSE(*ended);
  EXPECT_EQ(ended->error().code, DeviceError::timeout) << ended->error().message;
  EXPECT_NE(ended->error().message.find("dropout"), std::string::npos);
  EXPECT_LT(std::chrono::steady_clock::now() - started, 5s);
  sim.control->faults_enabled = false;  // the fault clears
  d.samples.clear();
  auto again = d.stream(5s, [](const ArmSample&) { return true; });
  ASSERT_TRUE(again.has_value());
  EXPECT_TRUE(*again);
  EXPECT_FALSE(d.samples.empty());
}

TEST(ArmDevice, ReconnectsWhenThePortComesBack) {
  // Machine seconds at time scale 10; the link goes down as soon as the
  // faults are switched on, once the driver is open and streaming.
  ArmSim sim("disconnect-after=0.1,reconnect-after=3", 10, 10, 1, false);
  Driver d(sim.link());
  ASSERT_TRUE(d.open());
  sim.control->faults_enabled = true;
  auto ended = d.stream(10s);
  ASSERT_TRUE(ended.has_value());
  ASSERT_FALSE(*ended);
  EXPECT_EQ(ended->error().code, DeviceError::disconnected) << ended->error().message;
  bool resumed = false;
  for (int i = 0; i < 50 && !resumed; ++i) {
    std::this_thread::sleep_for(100ms);
    d.samples.clear();
    auto again = d.stream(1s, [](const ArmSample&) { return true; });
    resumed = again && *again && !d.samples.empty();
  }
  EXPECT_TRUE(resumed) << "no stream after the port came back";
}

TEST(ArmDevice, CorruptedBytesEndInAProtocolErrorOrCostSamplesNeverAHang) {
  ArmSim sim("corrupt=0.002", 10, 10, 1);
  Driver d(sim.link());
  ASSERT_TRUE(d.open());
  // A flipped bit gives a garbage line (skipped) or a valid line with a wrong
  // number; a wrong timestamp shows up as time going backwards.
  for (int i = 0; i < 3; ++i) {
    std::size_t count = 0;
    auto ended = d.stream(10s, [&count](const ArmSample&) { return ++count >= 300; });
    ASSERT_TRUE(ended.has_value()) << "the stream hung";
    if (!*ended) {
      EXPECT_EQ(ended->error().code, DeviceError::protocol) << ended->error().message;
    }
  }
  sim.control->faults_enabled = false;
  std::this_thread::sleep_for(100ms);
  std::size_t count = 0;
  auto clean = d.stream(10s, [&count](const ArmSample&) { return ++count >= 300; });
  ASSERT_TRUE(clean.has_value());
  EXPECT_TRUE(*clean) << clean->error().message;
}

TEST(ArmDevice, TimestampsGoingBackwardsEndTheStream) {
  const auto link = temp_link();
  auto pty = sim::Pty::open(link);
  ASSERT_TRUE(pty) << pty.error().message;
  Driver d(link);
  const std::string first = "# hand-written arm\r\n";
  ASSERT_EQ(::write(pty->master_fd(), first.data(), first.size()), static_cast<ssize_t>(first.size()));
  ASSERT_TRUE(d.open());
  std::promise<Result<void>> p;
  auto f = p.get_future();
  d.device->start_stream([](const ArmSample&) {}, [&p](Result<void> r) { p.set_value(r); });
  std::this_thread::sleep_for(50ms);
  const std::string lines = "P 100 1 2 3 0\r\nP 110 1 2 3 1\r\ngarbage\r\nP 105 1 2 3 0\r\n";
  ASSERT_EQ(::write(pty->master_fd(), lines.data(), lines.size()), static_cast<ssize_t>(lines.size()));
  ASSERT_EQ(f.wait_for(3s), std::future_status::ready);
  auto r = f.get();
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, DeviceError::protocol);
  EXPECT_NE(r.error().message.find("backwards"), std::string::npos) << r.error().message;
}

}  // namespace
}  // namespace lamina::drivers
