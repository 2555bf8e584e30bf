// The GRBL driver against lamina-sim's GRBL emulator over a real pty: the
// real binary as a child process, and the emulator in-process on its own
// thread where a test needs to switch faults on and off.
#include "drivers/grbl_device.hpp"

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <future>
#include <mutex>
#include <optional>
#include <thread>

#include <boost/asio/executor_work_guard.hpp>
#include <boost/asio/io_context.hpp>
#include <gtest/gtest.h>
#include <spdlog/sinks/base_sink.h>
#include <spdlog/sinks/null_sink.h>
#include <spdlog/sinks/stdout_sinks.h>
#include <spdlog/spdlog.h>

#include "sim/grbl_emulator.hpp"
#include "sim/part.hpp"
#include "sim/pty.hpp"

namespace lamina::drivers {
namespace {

using namespace std::chrono_literals;

/// Silent, unless LAMINA_TEST_LOG is set (then everything goes to stderr).
std::shared_ptr<spdlog::logger> quiet(const char* name) {
  if (std::getenv("LAMINA_TEST_LOG")) {
    auto log = std::make_shared<spdlog::logger>(name, std::make_shared<spdlog::sinks::stderr_sink_mt>());
    log->set_level(spdlog::level::trace);
    return log;
  }
  return std::make_shared<spdlog::logger>(name, std::make_shared<spdlog::sinks::null_sink_mt>());
}

std::string temp_link(const char* what) {
  static int counter = 0;
  return (std::filesystem::temp_directory_path() /
          ("lamina-" + std::string(what) + "-" + std::to_string(::getpid()) + "-" + std::to_string(counter++)))
      .string();
}

/// Run `initiate(handler)` and wait at most `bound` for the handler; a test
/// that would hang fails instead.
template <class T, class Initiate>
Result<T> within(std::chrono::milliseconds bound, Initiate&& initiate) {
  auto promise = std::make_shared<std::promise<Result<T>>>();
  auto future = promise->get_future();
  initiate(Handler<T>([promise](Result<T> r) { promise->set_value(std::move(r)); }));
  if (future.wait_for(bound) != std::future_status::ready) {
    ADD_FAILURE() << "operation did not complete within " << bound.count() << " ms";
    return make_error(DeviceError::timeout, "test bound exceeded");
  }
  return future.get();
}

constexpr Vec3 k_centre{150, 150, 25};  // sphere:25 placed at (150,150,0)
constexpr double k_ball_centre_radius = 26;  // sphere radius + stylus radius 1

/// The emulator in-process on a pty.
class Emulator {
public:
  explicit Emulator(const std::string& faults, bool faults_on, double noise = 0) {
    link_ = temp_link("grbl-dev");
    sim::PartOptions po;
    po.place = sim::Vec3{150, 150, 0};
    sim::MachineOptions mo;
    mo.require_homing = false;
    mo.noise_sigma_mm = noise;
    auto fs = sim::parse_fault_spec(faults);
    mo.missed_touch_probability = fs.miss_probability;
    mo.false_touch_probability = fs.false_touch_probability;
    machine_ = std::make_unique<sim::Machine>(sim::Part::load("sphere:25", po), mo);
    control->faults_enabled = faults_on;
    options_.pty_link = link_;
    options_.faults = fs;
    options_.time_scale = 20;
    options_.control = control;
    std::promise<void> ready;
    auto f = ready.get_future();
    options_.on_ready = [&ready](const std::string&) { ready.set_value(); };
    thread_ = std::thread([this] { (void)sim::run_grbl_emulator(*machine_, options_, quiet("emulator"), stop_); });
    if (f.wait_for(10s) != std::future_status::ready) ADD_FAILURE() << "emulator did not come up";
  }
  ~Emulator() {
    stop_ = true;
    thread_.join();
  }
  const std::string& link() const { return link_; }
  std::shared_ptr<sim::EmulatorControl> control = std::make_shared<sim::EmulatorControl>();

private:
  std::string link_;
  std::unique_ptr<sim::Machine> machine_;
  sim::GrblEmulatorOptions options_;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

/// A driver on its own io_context thread.
class Driver {
public:
  // motion_margin: beyond the move's own time. 3 s by default: under ASan,
  // with a browser test beside it, the emulator thread can lag a second.
  explicit Driver(const std::string& port, std::chrono::milliseconds reply_timeout = 1000ms,
                  std::chrono::milliseconds motion_margin = 3000ms) {
    GrblOptions o;
    o.port = port;
    o.reply_timeout = reply_timeout;
    o.handshake_timeout = 3000ms;
    o.motion_margin = motion_margin;
    device = std::make_unique<GrblDevice>(io_.get_executor(), o, quiet("driver"));
    thread_ = std::thread([this] { io_.run(); });
  }
  ~Driver() {
    device->close();
    device.reset();
    guard_.reset();
    thread_.join();
  }
  Result<void> open() {
    auto r = within<void>(10s, [&](auto h) { device->open(h); });
    if (!r) ADD_FAILURE() << "open: " << r.error().message;
    return r;
  }
  Result<Vec3> home() { return within<Vec3>(10s, [&](auto h) { device->home(h); }); }
  Result<Vec3> move(Vec3 p, double feed = 0) { return within<Vec3>(10s, [&](auto h) { device->move_to(p, feed, h); }); }
  Result<ProbeOutcome> probe(Vec3 p, double feed = 600) {
    return within<ProbeOutcome>(10s, [&](auto h) { device->probe(p, feed, h); });
  }
  Result<DeviceStatus> status() { return within<DeviceStatus>(5s, [&](auto h) { device->query_status(h); }); }
  /// Wait (bounded) until the driver reports the machine idle again.
  bool wait_idle(std::chrono::milliseconds bound = 8000ms) {
    const auto deadline = std::chrono::steady_clock::now() + bound;
    while (std::chrono::steady_clock::now() < deadline) {
      auto s = status();
      if (s && s->state == DeviceState::idle) return true;
      std::this_thread::sleep_for(50ms);
    }
    return false;
  }
  std::unique_ptr<GrblDevice> device;

private:
  boost::asio::io_context io_;
  boost::asio::executor_work_guard<boost::asio::io_context::executor_type> guard_{io_.get_executor()};
  std::thread thread_;
};

double norm(const Vec3& a, const Vec3& b) { return std::hypot(a.x - b.x, a.y - b.y, a.z - b.z); }

/// Probe the sphere along `direction` (unit, z >= 0) from outside; yields the hit.
Result<ProbeOutcome> probe_sphere(Driver& d, Vec3 direction) {
  const Vec3 start{k_centre.x + 40 * direction.x, k_centre.y + 40 * direction.y, k_centre.z + 40 * direction.z};
  const Vec3 inside{k_centre.x + 10 * direction.x, k_centre.y + 10 * direction.y, k_centre.z + 10 * direction.z};
  for (Vec3 p : {Vec3{start.x, start.y, 100}, start}) {
    auto m = d.move(p);
    if (!m) return m.error();
  }
  auto hit = d.probe(inside);
  if (!hit) return hit;
  // Retract along the approach line, as a CMM does, then up to clearance.
  for (Vec3 p : {start, Vec3{start.x, start.y, 100}}) {
    auto m = d.move(p);
    if (!m) return m.error();
  }
  return hit;
}

/// A process running the real lamina-sim binary.
class SimProcess {
public:
  explicit SimProcess(std::vector<std::string> args) {
    int out[2];
    if (::pipe(out) != 0) return;
    pid_ = ::fork();
    if (pid_ == 0) {
      ::dup2(out[1], 1);
      ::close(out[0]);
      std::vector<char*> argv;
      static std::string binary = std::string(LAMINA_BINARY_DIR) + "/sim/lamina-sim";
      argv.push_back(binary.data());
      for (auto& a : args) argv.push_back(a.data());
      argv.push_back(nullptr);
      ::execv(binary.c_str(), argv.data());
      std::_Exit(127);
    }
    ::close(out[1]);
    stdout_ = ::fdopen(out[0], "r");
  }
  /// The "serving ... on ENDPOINT" line (empty when it never came).
  std::string ready_line() {
    char line[512];
    if (!stdout_ || !std::fgets(line, sizeof line, stdout_)) return {};
    return line;
  }
  ~SimProcess() {
    if (pid_ > 0) {
      ::kill(pid_, SIGTERM);
      int status = 0;
      for (int i = 0; i < 100 && ::waitpid(pid_, &status, WNOHANG) == 0; ++i) std::this_thread::sleep_for(20ms);
      if (::waitpid(pid_, &status, WNOHANG) == 0) {
        ::kill(pid_, SIGKILL);
        ::waitpid(pid_, &status, 0);
      }
    }
    if (stdout_) std::fclose(stdout_);
  }

private:
  pid_t pid_ = -1;
  FILE* stdout_ = nullptr;
};

std::vector<Vec3> directions() {
  std::vector<Vec3> out;
  for (double elevation : {0.0, 0.4, 0.8, 1.2, 1.5707963})
    for (int k = 0; k < (elevation > 1.5 ? 1 : 6); ++k) {
      const double azimuth = k * 2 * M_PI / 6 + elevation;
      out.push_back({std::cos(elevation) * std::cos(azimuth), std::cos(elevation) * std::sin(azimuth), std::sin(elevation)});
    }
  return out;
}

TEST(GrblDevice, ProbesASphereFromManyDirectionsThroughTheRealSimBinary) {
  const auto link = temp_link("grbl-bin");
  SimProcess sim({"--object", "sphere:25", "--place", "150,150,0", "--protocol", "grbl", "--pty", link, "--noise",
                  "0.001", "--seed", "7", "--time-scale", "20", "--log-level", "off"});
  ASSERT_EQ(sim.ready_line(), "lamina-sim: serving grbl on " + link + "\n");
  Driver d(link);
  ASSERT_TRUE(d.open()) << "open";
  auto home = d.home();
  ASSERT_TRUE(home) << home.error().message;
  EXPECT_EQ(*home, (Vec3{0, 0, 200}));
  for (const Vec3& dir : directions()) {
    auto hit = probe_sphere(d, dir);
    ASSERT_TRUE(hit) << hit.error().message;
    ASSERT_TRUE(hit->touched);
    // Truth: the ball centre lies 26 mm from the sphere's centre; noise 1 um
    // one sigma, tessellation 2 um, GRBL's 3 decimals.
    EXPECT_NEAR(norm(hit->position, k_centre), k_ball_centre_radius, 0.002 + 5 * 0.001 + 0.001)
        << "direction " << dir.x << "," << dir.y << "," << dir.z;
  }
  auto status = d.status();
  ASSERT_TRUE(status);
  EXPECT_EQ(status->state, DeviceState::idle);
}

TEST(GrblDevice, RefusesTargetsOutsideTheEnvelopeBeforeSendingAByte) {
  Emulator emulator("", false);
  Driver d(emulator.link());
  ASSERT_TRUE(d.open());
  const auto before = emulator.control->commands.load();
  auto m = d.move({150, 150, 250});
  ASSERT_FALSE(m);
  EXPECT_EQ(m.error().code, DeviceError::outside_envelope);
  auto p = d.probe({-1, 0, 0});
  ASSERT_FALSE(p);
  EXPECT_EQ(p.error().code, DeviceError::outside_envelope);
  EXPECT_EQ(emulator.control->commands.load(), before);
}

/// Under a byte fault each probe ends (hit, or a protocol/timeout error)
/// within its bound; once the fault clears, probing works again.
void survives_byte_fault(const std::string& fault, std::chrono::milliseconds reply_timeout, int attempts) {
  Emulator emulator(fault, false);
  // Delayed replies must outlast the bound to be seen; other faults keep the default margin.
  Driver d(emulator.link(), reply_timeout, fault.starts_with("delay") ? reply_timeout : 1000ms);
  ASSERT_TRUE(d.open());
  emulator.control->faults_enabled = true;
  int errors = 0, hits = 0;
  for (int i = 0; i < attempts; ++i) {
    const auto started = std::chrono::steady_clock::now();
    auto hit = probe_sphere(d, {0, 0, 1});
    EXPECT_LT(std::chrono::steady_clock::now() - started, 8s);
    if (hit) {
      ++hits;
      EXPECT_TRUE(hit->touched);
      if (hit->touched) {
        EXPECT_NEAR(norm(hit->position, k_centre), k_ball_centre_radius, 0.0035);
      }
    } else {
      ++errors;
      const auto code = hit.error().code;
      EXPECT_TRUE(code == DeviceError::protocol || code == DeviceError::timeout || code == DeviceError::busy ||
                  code == DeviceError::alarm || code == DeviceError::rejected)
          << hit.error().message;
      // The daemon shows this as the fault's reason: it must say which machine.
      EXPECT_NE(hit.error().message.find(emulator.link()), std::string::npos) << hit.error().message;
      std::this_thread::sleep_for(300ms);
    }
  }
  EXPECT_GT(errors, 0) << "the fault " << fault << " was never seen";
  emulator.control->faults_enabled = false;
  ASSERT_TRUE(d.wait_idle()) << "no recovery after " << fault;
  auto hit = probe_sphere(d, {1, 0, 0});
  ASSERT_TRUE(hit) << hit.error().message;
  EXPECT_NEAR(norm(hit->position, k_centre), k_ball_centre_radius, 0.0035);
}

TEST(GrblDevice, SurvivesDroppedBytes) { survives_byte_fault("drop=0.03", 500ms, 4); }
TEST(GrblDevice, SurvivesCorruptedBytes) { survives_byte_fault("corrupt=0.03", 500ms, 4); }
TEST(GrblDevice, SurvivesDelayedReplies) { survives_byte_fault("delay=600", 250ms, 2); }

TEST(GrblDevice, ReconnectsAfterThePortVanishes) {
  Emulator emulator("disconnect-commands=8,reconnect-after=10", true);  // 10 machine s = 0.5 s
  Driver d(emulator.link());
  ASSERT_TRUE(d.open());
  auto hit = probe_sphere(d, {0, 1, 0});  // its G38.3 is command 8: the link goes
  ASSERT_FALSE(hit);
  EXPECT_EQ(hit.error().code, DeviceError::disconnected) << hit.error().message;
  ASSERT_TRUE(d.wait_idle(10s)) << "the driver did not reconnect";
  auto again = probe_sphere(d, {0, 1, 0});
  ASSERT_TRUE(again) << again.error().message;
  EXPECT_NEAR(norm(again->position, k_centre), k_ball_centre_radius, 0.0035);
}

/// Counts the warnings logged.
struct CountingSink final : spdlog::sinks::base_sink<std::mutex> {
  std::atomic<int> warnings{0};
  void sink_it_(const spdlog::details::log_msg& msg) override {
    if (msg.level == spdlog::level::warn) ++warnings;
  }
  void flush_() override {}
};

TEST(GrblDevice, SomethingThatIsNotGrblFailsTheOpenWithoutFloodingTheLog) {
  // Like `socat PTY,link=... SYSTEM:'yes garbage'`: bad lines as fast as the pty takes them.
  const std::string link = temp_link("grbl-garbage");
  auto pty = sim::Pty::open(link);
  ASSERT_TRUE(pty) << pty.error().message;
  std::atomic<bool> stop{false};
  std::thread babbler([&] {
    std::string chunk;
    for (int i = 0; i < 100; ++i) chunk += "garbage\r\n";
    while (!stop) {
      if (::write(pty->master_fd(), chunk.data(), chunk.size()) < 0) std::this_thread::sleep_for(1ms);
    }
  });
  auto sink = std::make_shared<CountingSink>();
  boost::asio::io_context io;
  auto guard = boost::asio::make_work_guard(io);
  std::thread runner([&io] { io.run(); });
  GrblOptions o;
  o.port = link;
  o.handshake_timeout = 3000ms;
  auto device = std::make_unique<GrblDevice>(io.get_executor(), o, std::make_shared<spdlog::logger>("driver", sink));
  auto opened = within<void>(10s, [&](auto h) { device->open(h); });
  ASSERT_FALSE(opened);
  EXPECT_NE(opened.error().message.find(link), std::string::npos) << opened.error().message;
  EXPECT_GE(sink->warnings.load(), 1) << "the garbage was not reported";
  EXPECT_LE(sink->warnings.load(), 6) << "one warning per bad line floods the log";
  stop = true;
  babbler.join();
  device->close();
  device.reset();
  guard.reset();
  runner.join();
}

TEST(GrblDevice, AnAlarmIsAFaultUntilCleared) {
  Emulator emulator("alarm-at=6", true);
  Driver d(emulator.link());
  ASSERT_TRUE(d.open());  // ^X, G21 G90 (error:9), $X, G21 G90: commands 1-3
  auto hit = probe_sphere(d, {0, 0, 1});
  ASSERT_FALSE(hit);
  EXPECT_EQ(hit.error().code, DeviceError::alarm);
  EXPECT_NE(hit.error().message.find("ALARM:1"), std::string::npos) << hit.error().message;
  EXPECT_NE(hit.error().message.find(emulator.link()), std::string::npos) << hit.error().message;
  auto s = d.status();
  ASSERT_TRUE(s);
  EXPECT_EQ(s->state, DeviceState::alarm);
  EXPECT_EQ(s->alarm_code, 1);
  ASSERT_TRUE(within<void>(10s, [&](auto h) { d.device->clear_alarm(h); }));
  auto again = probe_sphere(d, {0, 0, 1});
  ASSERT_TRUE(again) << again.error().message;
  EXPECT_TRUE(again->touched);
}

TEST(GrblDevice, AMissIsAMissAndAFalseTouchIsReported) {
  {
    Emulator emulator("miss=1", true);
    Driver d(emulator.link());
    ASSERT_TRUE(d.open());
    auto hit = probe_sphere(d, {0, 0, 1});
    ASSERT_TRUE(hit) << hit.error().message;
    EXPECT_FALSE(hit->touched);
  }
  {
    Emulator emulator("false-touch=1", true);
    Driver d(emulator.link());
    ASSERT_TRUE(d.open());
    ASSERT_TRUE(d.move({20, 20, 100}));
    auto hit = d.probe({20, 20, 10});
    ASSERT_TRUE(hit) << hit.error().message;
    EXPECT_TRUE(hit->touched);  // the driver cannot know the air triggered; it reports it
    EXPECT_GT(norm(hit->position, k_centre), 100);
  }
}

TEST(GrblDevice, AProbeStartingInContactIsAnError) {
  Emulator emulator("", false);
  Driver d(emulator.link());
  ASSERT_TRUE(d.open());
  ASSERT_TRUE(d.move({150, 150, 100}));
  auto hit = d.probe({150, 150, 40});
  ASSERT_TRUE(hit && hit->touched);
  auto deeper = d.probe({150, 150, 30});  // from where it touched, into the part
  ASSERT_FALSE(deeper);
  EXPECT_EQ(deeper.error().code, DeviceError::probe_in_contact) << deeper.error().message;
}

TEST(GrblDevice, StopEndsAMoveAtOnceAndTheMachineKeepsWorking) {
  Emulator emulator("", false);
  Driver d(emulator.link());
  ASSERT_TRUE(d.open());
  auto promise = std::make_shared<std::promise<Result<Vec3>>>();
  auto future = promise->get_future();
  d.device->move_to({290, 290, 190}, 100, [promise](Result<Vec3> r) { promise->set_value(std::move(r)); });
  std::this_thread::sleep_for(200ms);
  d.device->stop();
  ASSERT_EQ(future.wait_for(2s), std::future_status::ready);
  auto r = future.get();
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, DeviceError::stopped);
  ASSERT_TRUE(d.wait_idle());
  auto hit = probe_sphere(d, {-1, 0, 0});
  ASSERT_TRUE(hit) << hit.error().message;
  EXPECT_NEAR(norm(hit->position, k_centre), k_ball_centre_radius, 0.0035);
}

}  // namespace
}  // namespace lamina::drivers
