// The Modbus driver against real peers: Lamina's emulator over loopback TCP
// and over a real pty (RTU), and a table emulator built on python3-pymodbus.
// Every wait is bounded: a handler that never runs fails the test instead of
// hanging it.

#include <netinet/in.h>
#include <poll.h>
#include <signal.h>
#include <spawn.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <boost/asio/executor_work_guard.hpp>
#include <boost/asio/io_context.hpp>

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <future>
#include <memory>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "drivers/modbus_device.hpp"
#include "sim/primitives.hpp"
#include "tests/sim/modbus_emulator_fixture.hpp"

extern char** environ;

namespace lamina {
namespace {

using drivers::DeviceError;
using drivers::ProbeOutcome;
using drivers::Result;
using drivers::Vec3;
using Clock = std::chrono::steady_clock;
using namespace std::chrono_literals;

constexpr double k_time_scale = 200;
constexpr double k_noise_mm = 0.002;
constexpr double k_clearance_z = 100;

class Rig {
public:
  Rig(sim::ModbusEmulatorOptions emulator, drivers::ModbusDeviceOptions device,
      sim::MachineOptions machine = test::EmulatorThread::default_machine())
      : emulator_(std::make_unique<test::EmulatorThread>(std::move(emulator), machine)),
        work_(boost::asio::make_work_guard(io_)) {
    io_thread_ = std::thread([this] { io_.run(); });
    device.port = emulator_->port();
    device.envelope = {{0, 0, 0}, {300, 300, 200}};
    device_ = std::make_unique<drivers::ModbusDevice>(io_.get_executor(), device, test::quiet_logger("modbus-device"));
  }
  /// A device on an external server (pymodbus).
  explicit Rig(drivers::ModbusDeviceOptions device) : work_(boost::asio::make_work_guard(io_)) {
    io_thread_ = std::thread([this] { io_.run(); });
    device_ = std::make_unique<drivers::ModbusDevice>(io_.get_executor(), device, test::quiet_logger("modbus-device"));
  }
  ~Rig() {
    device_.reset();
    work_.reset();
    io_.stop();
    io_thread_.join();
  }

  drivers::ModbusDevice& device() { return *device_; }
  test::EmulatorThread& emulator() { return *emulator_; }

  /// Start `initiate(handler)` and wait for the handler at most `limit`.
  template <class T, class Initiate>
  std::optional<Result<T>> bounded(Initiate initiate, std::chrono::milliseconds limit = 10000ms) {
    auto promise = std::make_shared<std::promise<Result<T>>>();
    auto future = promise->get_future();
    initiate(drivers::Handler<T>([promise](Result<T> r) { promise->set_value(std::move(r)); }));
    if (future.wait_for(limit) != std::future_status::ready) return std::nullopt;
    return future.get();
  }

  Result<void> open() {
    auto r = bounded<void>([&](auto h) { device_->open(h); });
    if (!r) return drivers::make_error(DeviceError::timeout, "open never completed");
    return *r;
  }
  Result<Vec3> home() {
    auto r = bounded<Vec3>([&](auto h) { device_->home(h); });
    if (!r) return drivers::make_error(DeviceError::timeout, "home never completed");
    return *r;
  }
  Result<Vec3> move(Vec3 p, double feed = 6000) {
    auto r = bounded<Vec3>([&](auto h) { device_->move_to(p, feed, h); });
    if (!r) return drivers::make_error(DeviceError::timeout, "move never completed");
    return *r;
  }
  Result<ProbeOutcome> probe(Vec3 p, double feed = 600) {
    auto r = bounded<ProbeOutcome>([&](auto h) { device_->probe(p, feed, h); });
    if (!r) return drivers::make_error(DeviceError::timeout, "probe never completed");
    return *r;
  }
  Result<void> clear_alarm() {
    auto r = bounded<void>([&](auto h) { device_->clear_alarm(h); });
    if (!r) return drivers::make_error(DeviceError::timeout, "clear_alarm never completed");
    return *r;
  }

  /// Up to the clearance height, across, down to `start`, then probe toward
  /// the sphere's centre from there. The first error on the way, or the hit.
  Result<ProbeOutcome> probe_from(Vec3 start, Vec3 target) {
    auto status = bounded<drivers::DeviceStatus>([&](auto h) { device_->query_status(h); });
    if (!status || !*status) return status ? status->error() : drivers::make_error(DeviceError::timeout, "status");
    const Vec3 here = (*status)->position;
    for (const Vec3& p : {Vec3{here.x, here.y, k_clearance_z}, Vec3{start.x, start.y, k_clearance_z}, start}) {
      if (auto m = move(p); !m) return m.error();
    }
    return probe(target);
  }

private:
  std::unique_ptr<test::EmulatorThread> emulator_;
  boost::asio::io_context io_;
  boost::asio::executor_work_guard<boost::asio::io_context::executor_type> work_;
  std::thread io_thread_;
  std::unique_ptr<drivers::ModbusDevice> device_;
};

sim::ModbusEmulatorOptions tcp_emulator(sim::FaultSpec faults = {}) {
  sim::ModbusEmulatorOptions o;
  o.transport = sim::ModbusTransport::tcp;
  o.port = 0;
  o.time_scale = k_time_scale;
  o.faults = faults;
  return o;
}

std::string pty_link(const char* tag) { return "/tmp/lamina-modbus-" + std::string(tag) + "-" + std::to_string(::getpid()); }

sim::ModbusEmulatorOptions rtu_emulator(const std::string& link, sim::FaultSpec faults = {}) {
  sim::ModbusEmulatorOptions o;
  o.transport = sim::ModbusTransport::rtu;
  o.pty_link = link;
  o.time_scale = k_time_scale;
  o.faults = faults;
  return o;
}

drivers::ModbusDeviceOptions tcp_device() {
  drivers::ModbusDeviceOptions d;
  d.link = drivers::ModbusLink::tcp;
  d.response_timeout = 100ms;
  d.retries = 3;
  return d;
}

drivers::ModbusDeviceOptions rtu_device(const std::string& link) {
  auto d = tcp_device();
  d.link = drivers::ModbusLink::rtu;
  d.serial_device = link;
  return d;
}

sim::MachineOptions noisy_machine() {
  auto m = test::EmulatorThread::default_machine();
  m.noise_sigma_mm = k_noise_mm;
  m.seed = 42;
  return m;
}

Vec3 direction(double theta_deg, double phi_deg) {
  const double t = theta_deg * M_PI / 180, p = phi_deg * M_PI / 180;
  return {std::sin(t) * std::cos(p), std::sin(t) * std::sin(p), std::cos(t)};
}

Vec3 along(Vec3 d, double mm) {
  return {test::k_sphere_centre.x + d.x * mm, test::k_sphere_centre.y + d.y * mm, test::k_sphere_centre.z + d.z * mm};
}

double distance(Vec3 a, Vec3 b) { return std::hypot(a.x - b.x, a.y - b.y, a.z - b.z); }

/// Probe the sphere from `directions`; each hit must sit on the ball-centre
/// sphere of radius R + r to the sim's noise (5 sigma) plus its tessellation.
void probe_sphere(Rig& rig, const std::vector<Vec3>& directions) {
  const double truth = test::k_sphere_radius_mm + test::k_stylus_radius_mm;
  const double tolerance = 5 * k_noise_mm + sim::k_primitive_tolerance_mm;
  double worst = 0;
  for (const Vec3& d : directions) {
    auto hit = rig.probe_from(along(d, truth + 8), along(d, truth - 8));
    ASSERT_TRUE(hit) << hit.error().message;
    ASSERT_TRUE(hit->touched) << "direction " << d.x << "," << d.y << "," << d.z;
    const Vec3 expected = along(d, truth);
    EXPECT_LT(distance(hit->position, expected), tolerance)
        << "hit " << hit->position.x << "," << hit->position.y << "," << hit->position.z;
    worst = std::max(worst, distance(hit->position, expected));
  }
  ::testing::Test::RecordProperty("worst_hit_error_um", std::to_string(worst * 1000));
}

std::vector<Vec3> many_directions() {
  std::vector<Vec3> out{direction(0, 0)};
  for (double theta : {30.0, 60.0, 90.0}) {
    for (double phi = 0; phi < 360; phi += 45) out.push_back(direction(theta, phi + theta));
  }
  return out;
}

// ----- the happy path ---------------------------------------------------------

TEST(ModbusDevice, TcpHomesMovesAndProbesASphereFromManyDirections) {
  Rig rig(tcp_emulator(), tcp_device(), noisy_machine());
  ASSERT_TRUE(rig.emulator().up());
  ASSERT_TRUE(rig.open()) << rig.open().error().message;
  auto home = rig.home();
  ASSERT_TRUE(home) << home.error().message;
  EXPECT_NEAR(home->z, 200, 1e-3);
  auto at = rig.move({20, 30, 150});
  ASSERT_TRUE(at) << at.error().message;
  EXPECT_NEAR(distance(*at, {20, 30, 150}), 0, 1e-3);
  probe_sphere(rig, many_directions());

  // A probe in free air is a miss, not an error.
  ASSERT_TRUE(rig.move({250, 250, 100}));
  auto miss = rig.probe({250, 250, 60});
  ASSERT_TRUE(miss) << miss.error().message;
  EXPECT_FALSE(miss->touched);
  EXPECT_NEAR(miss->position.z, 60, 1e-3);
}

TEST(ModbusDevice, RtuOverARealPtyProbesTheSphere) {
  const auto link = pty_link("rtu");
  Rig rig(rtu_emulator(link), rtu_device(link), noisy_machine());
  ASSERT_TRUE(rig.emulator().up()) << rig.emulator().error().value_or("");
  auto opened = rig.open();
  ASSERT_TRUE(opened) << opened.error().message;
  ASSERT_TRUE(rig.home());
  probe_sphere(rig, {direction(0, 0), direction(45, 10), direction(45, 130), direction(90, 200), direction(90, 300)});
}

TEST(ModbusDevice, StatusReportsHomedAndPosition) {
  Rig rig(tcp_emulator(), tcp_device());
  ASSERT_TRUE(rig.open());
  auto s = rig.bounded<drivers::DeviceStatus>([&](auto h) { rig.device().query_status(h); });
  ASSERT_TRUE(s && *s);
  EXPECT_FALSE((*s)->homed);
  ASSERT_TRUE(rig.home());
  s = rig.bounded<drivers::DeviceStatus>([&](auto h) { rig.device().query_status(h); });
  ASSERT_TRUE(s && *s);
  EXPECT_TRUE((*s)->homed);
  EXPECT_EQ((*s)->state, drivers::DeviceState::idle);
  EXPECT_NEAR((*s)->position.z, 200, 1e-3);
}

// ----- refusals before any byte ------------------------------------------------

TEST(ModbusDevice, RefusesTargetsOutsideTheEnvelopeWithoutSendingAByte) {
  Rig rig(tcp_emulator(), tcp_device());
  ASSERT_TRUE(rig.open());
  ASSERT_TRUE(rig.home());
  const auto requests = rig.emulator().control().requests.load();
  auto far = rig.move({10, 10, 250});
  ASSERT_FALSE(far);
  EXPECT_EQ(far.error().code, drivers::make_error_code(DeviceError::outside_envelope));
  auto below = rig.probe({-0.5, 10, 50});
  ASSERT_FALSE(below);
  EXPECT_EQ(below.error().code, drivers::make_error_code(DeviceError::outside_envelope));
  std::this_thread::sleep_for(20ms);
  EXPECT_EQ(rig.emulator().control().requests.load(), requests);
}

TEST(ModbusDevice, OperationsBeforeOpenFailAsNotOpen) {
  Rig rig(tcp_emulator(), tcp_device());
  auto p = rig.probe({150, 150, 10});
  ASSERT_FALSE(p);
  EXPECT_EQ(p.error().code, drivers::make_error_code(DeviceError::not_open));
}

TEST(ModbusDevice, OpenWithNoServerFailsInBoundedTime) {
  auto d = tcp_device();
  d.port = 1;  // nothing listens there
  Rig rig(d);
  const auto t0 = Clock::now();
  auto r = rig.open();
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, drivers::make_error_code(DeviceError::disconnected)) << r.error().message;
  EXPECT_LT(Clock::now() - t0, 2s);
}

/// Not a Modbus server: something on the port that answers every connection
/// with "garbage\n" as fast as the socket takes it, for at most `flood` per
/// connection (`socat TCP-LISTEN:P,fork SYSTEM:'yes garbage'` in e2e_faults).
class FloodServer {
public:
  explicit FloodServer(std::chrono::milliseconds flood) : flood_(flood) {
    fd_ = ::socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    socklen_t len = sizeof a;
    if (fd_ < 0 || ::bind(fd_, reinterpret_cast<sockaddr*>(&a), len) != 0 || ::listen(fd_, 8) != 0 ||
        ::getsockname(fd_, reinterpret_cast<sockaddr*>(&a), &len) != 0) {
      ADD_FAILURE() << "flood server: cannot listen";
      return;
    }
    port_ = ntohs(a.sin_port);
    accept_thread_ = std::thread([this] { accept_loop(); });
  }
  ~FloodServer() {
    stop_ = true;
    if (accept_thread_.joinable()) accept_thread_.join();
    for (auto& t : floods_) t.join();
    if (fd_ >= 0) ::close(fd_);
  }
  int port() const { return port_; }
  int connections() const { return connections_; }

private:
  void accept_loop() {
    while (!stop_) {
      pollfd p{fd_, POLLIN, 0};
      if (::poll(&p, 1, 20) <= 0) continue;
      const int c = ::accept(fd_, nullptr, nullptr);
      if (c < 0) continue;
      ++connections_;
      floods_.emplace_back([this, c] {
        std::string chunk;
        while (chunk.size() < 65536) chunk += "garbage\n";
        const auto until = Clock::now() + flood_;
        while (!stop_ && Clock::now() < until) {
          if (::send(c, chunk.data(), chunk.size(), MSG_NOSIGNAL) < 0) break;
        }
        ::close(c);
      });
    }
  }
  std::chrono::milliseconds flood_;
  int fd_ = -1;
  int port_ = 0;
  std::atomic<bool> stop_{false};
  std::atomic<int> connections_{0};
  std::thread accept_thread_;
  std::vector<std::thread> floods_;
};

TEST(ModbusDevice, APeerThatFloodsGarbageFailsOpenInBoundedTime) {
  // modbus_flush on TCP reads until the socket is empty: behind a peer that
  // never stops talking it never returned, and laminad hung in open.
  FloodServer peer(8000ms);
  auto d = tcp_device();
  d.host = "127.0.0.1";
  d.port = peer.port();
  Rig rig(d);
  const auto t0 = Clock::now();
  auto r = rig.open();
  const auto took = Clock::now() - t0;
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, drivers::make_error_code(DeviceError::protocol)) << r.error().message;
  EXPECT_NE(r.error().message.find("127.0.0.1:" + std::to_string(peer.port())), std::string::npos) << r.error().message;
  // 4 attempts, backoff 10+20+40 ms: well under a second of work.
  EXPECT_LT(took, 3s);
  EXPECT_GE(peer.connections(), 2) << "a bad reply on TCP reconnects";
}

// ----- device-side refusals ------------------------------------------------------

TEST(ModbusDevice, CollisionAlarmIsTypedAndClearable) {
  Rig rig(tcp_emulator(), tcp_device());
  ASSERT_TRUE(rig.open());
  ASSERT_TRUE(rig.home());
  ASSERT_TRUE(rig.move({150, 150, 100}));
  auto into = rig.move({150, 150, 20});  // through the sphere
  ASSERT_FALSE(into);
  EXPECT_EQ(into.error().code, drivers::make_error_code(DeviceError::probe_in_contact)) << into.error().message;
  auto blocked = rig.move({150, 150, 120});
  ASSERT_FALSE(blocked);
  EXPECT_EQ(blocked.error().code, drivers::make_error_code(DeviceError::probe_in_contact));
  ASSERT_TRUE(rig.clear_alarm());
  auto hit = rig.probe({150, 150, 20});
  ASSERT_TRUE(hit) << hit.error().message;
  EXPECT_TRUE(hit->touched);
}

TEST(ModbusDevice, StopCutsAMoveShortAndASecondMotionIsBusy) {
  auto emulator = tcp_emulator();
  emulator.time_scale = 1;  // a real-time table: 100 mm at 600 mm/min is 10 s
  Rig rig(emulator, tcp_device());
  ASSERT_TRUE(rig.open());
  ASSERT_TRUE(rig.home());
  auto promise = std::make_shared<std::promise<Result<Vec3>>>();
  auto future = promise->get_future();
  rig.device().move_to({100, 0, 200}, 600, [promise](Result<Vec3> r) { promise->set_value(std::move(r)); });
  std::this_thread::sleep_for(150ms);
  auto busy = rig.probe({100, 0, 150});
  ASSERT_FALSE(busy);
  EXPECT_EQ(busy.error().code, drivers::make_error_code(DeviceError::busy));
  auto moving = rig.bounded<drivers::DeviceStatus>([&](auto h) { rig.device().query_status(h); });
  ASSERT_TRUE(moving && *moving);
  EXPECT_EQ((*moving)->state, drivers::DeviceState::moving);

  const auto t0 = Clock::now();
  rig.device().stop();
  ASSERT_EQ(future.wait_for(2s), std::future_status::ready);
  EXPECT_LT(Clock::now() - t0, 500ms);
  auto r = future.get();
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, drivers::make_error_code(DeviceError::stopped));
  auto s = rig.bounded<drivers::DeviceStatus>([&](auto h) { rig.device().query_status(h); });
  ASSERT_TRUE(s && *s);
  EXPECT_EQ((*s)->state, drivers::DeviceState::idle);
  EXPECT_GT((*s)->position.x, 0.0);
  EXPECT_LT((*s)->position.x, 20.0);
}

// ----- faults: the right error in bounded time, then a new probe works -------------

/// Probe from above until an operation fails (at most `tries`); the failure.
std::optional<Result<ProbeOutcome>> probe_until_failure(Rig& rig, int tries, Clock::duration* took) {
  for (int i = 0; i < tries; ++i) {
    const auto t0 = Clock::now();
    auto r = rig.probe_from({150, 150, 60}, {150, 150, 40});
    *took = Clock::now() - t0;
    if (!r) return r;
  }
  return std::nullopt;
}

void expect_probe_works_again(Rig& rig) {
  auto hit = rig.probe_from({150, 150, 60}, {150, 150, 40});
  ASSERT_TRUE(hit) << hit.error().message;
  EXPECT_TRUE(hit->touched);
  EXPECT_NEAR(hit->position.z, 51, 0.003);
}

TEST(ModbusDevice, ExceptionReplyFailsWithTheCodeThenProbingResumes) {
  sim::FaultSpec f;
  f.modbus_exception_every = 23;
  Rig rig(tcp_emulator(f), tcp_device());
  ASSERT_TRUE(rig.open());
  auto home = rig.home();
  if (!home) home = rig.home();  // the exception may land on homing
  ASSERT_TRUE(home) << home.error().message;
  Clock::duration took{};
  auto failure = probe_until_failure(rig, 20, &took);
  ASSERT_TRUE(failure.has_value()) << "the exception fault never showed";
  EXPECT_EQ(failure->error().code, drivers::make_error_code(DeviceError::modbus_exception)) << failure->error().message;
  EXPECT_TRUE(failure->error().message.find("exception 4") != std::string::npos) << failure->error().message;
  EXPECT_LT(took, 2s);
  rig.emulator().control().faults_enabled = false;
  expect_probe_works_again(rig);
}

TEST(ModbusDevice, SilenceTimesOutInBoundedTimeThenProbingResumes) {
  sim::FaultSpec f;
  f.silence_after_requests = 40;
  Rig rig(tcp_emulator(f), tcp_device());
  ASSERT_TRUE(rig.open());
  ASSERT_TRUE(rig.home());
  Clock::duration took{};
  auto failure = probe_until_failure(rig, 20, &took);
  ASSERT_TRUE(failure.has_value());
  EXPECT_EQ(failure->error().code, drivers::make_error_code(DeviceError::timeout)) << failure->error().message;
  // 4 attempts of 100 ms, backoff 10+20+40 ms, one stop attempt of 100 ms.
  EXPECT_LT(took, 1500ms);
  rig.emulator().control().faults_enabled = false;
  expect_probe_works_again(rig);
}

TEST(ModbusDevice, RtuSilenceTimesOutThenProbingResumes) {
  const auto link = pty_link("rtu-silence");
  sim::FaultSpec f;
  f.silence_after_requests = 30;
  Rig rig(rtu_emulator(link, f), rtu_device(link));
  ASSERT_TRUE(rig.open());
  ASSERT_TRUE(rig.home());
  Clock::duration took{};
  auto failure = probe_until_failure(rig, 20, &took);
  ASSERT_TRUE(failure.has_value());
  EXPECT_EQ(failure->error().code, drivers::make_error_code(DeviceError::timeout)) << failure->error().message;
  EXPECT_LT(took, 1500ms);
  rig.emulator().control().faults_enabled = false;
  expect_probe_works_again(rig);
}

TEST(ModbusDevice, ShortDelayIsToleratedLongDelayTimesOut) {
  {
    sim::FaultSpec f;
    f.delay_ms = 20;
    Rig rig(tcp_emulator(f), tcp_device());
    ASSERT_TRUE(rig.open());
    ASSERT_TRUE(rig.home());
    expect_probe_works_again(rig);
  }
  sim::FaultSpec f;
  f.delay_ms = 150;  // beyond the 100 ms response timeout
  Rig rig(tcp_emulator(f), tcp_device());
  const auto t0 = Clock::now();
  auto opened = rig.open();
  ASSERT_FALSE(opened);
  EXPECT_EQ(opened.error().code, drivers::make_error_code(DeviceError::timeout)) << opened.error().message;
  EXPECT_LT(Clock::now() - t0, 1500ms);
  rig.emulator().control().faults_enabled = false;
  // Late replies to the abandoned requests are still on their way: the
  // driver must not take them for answers (home and the probes below check
  // what it reads). On a loaded machine the 100 ms response timeout may
  // still expire once more, as it would on a busy fieldbus: an operator
  // retries, so does the test, a few times.
  auto reopened = rig.open();
  for (int attempt = 1; attempt < 4 && !reopened; ++attempt) {
    std::printf("open after the delay cleared, attempt %d: %s\n", attempt, reopened.error().message.c_str());
    std::this_thread::sleep_for(200ms);
    reopened = rig.open();
  }
  ASSERT_TRUE(reopened) << "open after the delay cleared: " << reopened.error().message;
  ASSERT_TRUE(rig.home());
  expect_probe_works_again(rig);
}

TEST(ModbusDevice, TcpDisconnectIsReportedAndTheDriverReconnects) {
  sim::FaultSpec f;
  f.disconnect_after_commands = 6;
  f.reconnect_after_s = 60;  // machine seconds: 0.3 s real
  Rig rig(tcp_emulator(f), tcp_device());
  ASSERT_TRUE(rig.open());
  ASSERT_TRUE(rig.home());
  Clock::duration took{};
  auto failure = probe_until_failure(rig, 10, &took);
  ASSERT_TRUE(failure.has_value());
  const auto code = failure->error().code;
  EXPECT_TRUE(code == drivers::make_error_code(DeviceError::disconnected) ||
              code == drivers::make_error_code(DeviceError::timeout))
      << failure->error().message;
  EXPECT_LT(took, 1500ms);
  EXPECT_EQ(rig.emulator().control().disconnects, 1u);
  const auto until = Clock::now() + 5s;
  while (!rig.emulator().control().listening && Clock::now() < until) std::this_thread::sleep_for(10ms);
  expect_probe_works_again(rig);
}

TEST(ModbusDevice, RtuPtyVanishesAndComesBack) {
  const auto link = pty_link("rtu-disconnect");
  sim::FaultSpec f;
  f.disconnect_after_commands = 6;
  f.reconnect_after_s = 60;
  Rig rig(rtu_emulator(link, f), rtu_device(link));
  ASSERT_TRUE(rig.open());
  ASSERT_TRUE(rig.home());
  Clock::duration took{};
  auto failure = probe_until_failure(rig, 10, &took);
  ASSERT_TRUE(failure.has_value());
  EXPECT_LT(took, 1500ms);
  EXPECT_EQ(rig.emulator().control().disconnects, 1u);
  const auto until = Clock::now() + 5s;
  while (!rig.emulator().control().listening && Clock::now() < until) std::this_thread::sleep_for(10ms);
  expect_probe_works_again(rig);
}

// ----- damaged reply frames (drop=, corrupt=): retried, and no hit is lost ----------

/// Probes the sphere from `directions` through a link that damages replies.
/// A damaged reply is retried by the driver; when every attempt of one
/// exchange was damaged the operation fails with a clear error (timeout or
/// protocol, never anything else) and the operator's retry of the same probe
/// must work. Every hit must be where the sphere is: a damaged reply is never
/// taken for a hit.
void probe_through_damage(Rig& rig, const std::vector<Vec3>& directions) {
  const double truth = test::k_sphere_radius_mm + test::k_stylus_radius_mm;
  const double tolerance = 5 * k_noise_mm + sim::k_primitive_tolerance_mm;
  auto homed = rig.home();
  for (int attempt = 1; attempt < 4 && !homed; ++attempt) homed = rig.home();
  ASSERT_TRUE(homed) << homed.error().message;
  int failures = 0;
  for (const Vec3& d : directions) {
    auto hit = rig.probe_from(along(d, truth + 8), along(d, truth - 8));
    for (int retry = 0; retry < 3 && !hit; ++retry) {
      ++failures;
      const auto code = hit.error().code;
      EXPECT_TRUE(code == drivers::make_error_code(DeviceError::timeout) ||
                  code == drivers::make_error_code(DeviceError::protocol))
          << hit.error().message;
      EXPECT_FALSE(hit.error().message.empty());
      hit = rig.probe_from(along(d, truth + 8), along(d, truth - 8));
    }
    ASSERT_TRUE(hit) << hit.error().message;
    ASSERT_TRUE(hit->touched);
    EXPECT_LT(distance(hit->position, along(d, truth)), tolerance)
        << "hit " << hit->position.x << "," << hit->position.y << "," << hit->position.z;
  }
  const auto& control = rig.emulator().control();
  EXPECT_GT(control.damaged_replies, 10u) << "the fault hardly acted: the test proves nothing";
  ::testing::Test::RecordProperty("damaged_replies", std::to_string(control.damaged_replies.load()));
  ::testing::Test::RecordProperty("failed_operations", std::to_string(failures));
  ::testing::Test::RecordProperty("requests", std::to_string(control.requests.load()));
}

TEST(ModbusDevice, RtuCorruptedRepliesAreRetriedAndNoHitIsLost) {
  const auto link = pty_link("rtu-corrupt");
  Rig rig(rtu_emulator(link, sim::parse_fault_spec("corrupt=0.003")), rtu_device(link), noisy_machine());
  ASSERT_TRUE(rig.emulator().up()) << rig.emulator().error().value_or("");
  ASSERT_TRUE(rig.open());
  probe_through_damage(rig, many_directions());
}

TEST(ModbusDevice, TcpDroppedAndCorruptedBytesAreRetriedAndNoHitIsLost) {
  Rig rig(tcp_emulator(sim::parse_fault_spec("drop=0.002,corrupt=0.01")), tcp_device(), noisy_machine());
  ASSERT_TRUE(rig.emulator().up());
  ASSERT_TRUE(rig.open());
  probe_through_damage(rig, many_directions());
}

// ----- a Modbus server that is not ours: python3-pymodbus ----------------------------

class PymodbusTable {
public:
  PymodbusTable() {
    int out[2];
    if (::pipe(out) != 0) return;
    posix_spawn_file_actions_t actions;
    posix_spawn_file_actions_init(&actions);
    posix_spawn_file_actions_adddup2(&actions, out[1], STDOUT_FILENO);
    posix_spawn_file_actions_addclose(&actions, out[0]);
    const std::string script = std::string(LAMINA_SOURCE_DIR) + "/tests/tools/pymodbus_table.py";
    std::vector<std::string> args{"/usr/bin/python3", script, "--port", "0", "--time-scale", "200"};
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    if (posix_spawn(&pid_, argv[0], &actions, nullptr, argv.data(), environ) != 0) pid_ = -1;
    posix_spawn_file_actions_destroy(&actions);
    ::close(out[1]);
    // The table prints "listening <port>" once its socket is bound.
    FILE* in = ::fdopen(out[0], "r");
    char line[128];
    if (pid_ > 0 && in != nullptr && std::fgets(line, sizeof line, in) != nullptr) {
      std::sscanf(line, "listening %d", &port_);
    }
    if (in != nullptr) std::fclose(in);
  }
  ~PymodbusTable() {
    if (pid_ > 0) {
      ::kill(pid_, SIGTERM);
      int status = 0;
      ::waitpid(pid_, &status, 0);
    }
  }
  int port() const { return port_; }

private:
  pid_t pid_ = -1;
  int port_ = 0;
};

TEST(ModbusDevice, DrivesAPymodbusTable) {
  PymodbusTable table;
  ASSERT_GT(table.port(), 0) << "tests/tools/pymodbus_table.py did not start (python3-pymodbus installed?)";
  auto d = tcp_device();
  d.port = table.port();
  d.response_timeout = 500ms;
  d.envelope = {{0, 0, 0}, {300, 300, 200}};
  Rig rig(d);
  auto opened = rig.open();
  ASSERT_TRUE(opened) << opened.error().message;
  auto home = rig.home();
  ASSERT_TRUE(home) << home.error().message;
  EXPECT_NEAR(home->z, 200, 1e-3);
  auto at = rig.move({150, 150, 100});
  ASSERT_TRUE(at) << at.error().message;
  EXPECT_NEAR(at->z, 100, 1e-3);
  // The table's touch rule: an analytic sphere, centre (150, 150, 25),
  // radius 25, stylus 1 mm: straight down touches at z = 51.
  auto hit = rig.probe({150, 150, 20});
  ASSERT_TRUE(hit) << hit.error().message;
  EXPECT_TRUE(hit->touched);
  EXPECT_NEAR(hit->position.z, 51, 1e-3);
  ASSERT_TRUE(rig.move({150, 250, 100}));
  auto miss = rig.probe({150, 250, 60});
  ASSERT_TRUE(miss) << miss.error().message;
  EXPECT_FALSE(miss->touched);
  auto far = rig.move({150, 150, 500});
  ASSERT_FALSE(far);
  EXPECT_EQ(far.error().code, drivers::make_error_code(DeviceError::outside_envelope));
}

}  // namespace
}  // namespace lamina
