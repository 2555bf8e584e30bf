// The I++ DME driver against real peers over loopback TCP: Lamina's I++ DME
// server (with the quirks of servers the project did not write, and its
// faults), a raw client that leaves a session open, and a peer that is not
// an I++ server at all. Every wait is bounded: a handler that never runs
// fails the test instead of hanging it.

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <boost/asio/executor_work_guard.hpp>
#include <boost/asio/io_context.hpp>
#include <spdlog/sinks/ostream_sink.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <future>
#include <memory>
#include <mutex>
#include <optional>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "drivers/ippdme_device.hpp"
#include "sim/primitives.hpp"
#include "tests/sim/ippdme_emulator_fixture.hpp"

namespace lamina {
namespace {

using drivers::DeviceError;
using drivers::ProbeOutcome;
using drivers::Result;
using drivers::Vec3;
using namespace std::chrono_literals;

constexpr double k_time_scale = 500;
constexpr double k_clearance_z = 100;

double distance(Vec3 a, Vec3 b) { return std::hypot(a.x - b.x, a.y - b.y, a.z - b.z); }

/// A logger whose lines a test can read.
struct CapturedLog {
  std::ostringstream text;
  std::mutex mutex;
  std::shared_ptr<spdlog::logger> logger;
  CapturedLog() {
    logger = std::make_shared<spdlog::logger>("ippdme-device", std::make_shared<spdlog::sinks::ostream_sink_mt>(text));
    logger->set_level(spdlog::level::debug);
  }
  std::string str() {
    logger->flush();
    return text.str();
  }
};

drivers::IppdmeOptions device_options(int port) {
  drivers::IppdmeOptions o;
  o.host = "127.0.0.1";
  o.port = port;
  o.envelope = {{-100, -100, 0}, {300, 300, 200}};
  o.stylus_radius_mm = test::k_stylus_radius_mm;
  o.touch_feed_mm_per_min = 300;
  o.travel_feed_mm_per_min = 3000;
  o.reply_timeout = 3000ms;
  o.connect_timeout = 3000ms;
  return o;
}

sim::IppdmeEmulatorOptions emulator_options(sim::FaultSpec faults = {}) {
  sim::IppdmeEmulatorOptions o;
  o.time_scale = k_time_scale;
  o.faults = faults;
  return o;
}

class Rig {
public:
  explicit Rig(sim::IppdmeEmulatorOptions emulator = emulator_options(),
               sim::MachineOptions machine = test::IppdmeEmulatorThread::default_machine(),
               std::function<void(drivers::IppdmeOptions&)> adjust = {})
      : emulator_(std::make_unique<test::IppdmeEmulatorThread>(std::move(emulator), machine)),
        work_(boost::asio::make_work_guard(io_)) {
    io_thread_ = std::thread([this] { io_.run(); });
    auto options = device_options(emulator_->port());
    if (adjust) adjust(options);
    make_device(options);
  }
  /// A device on another server (one the test runs itself).
  explicit Rig(drivers::IppdmeOptions options) : work_(boost::asio::make_work_guard(io_)) {
    io_thread_ = std::thread([this] { io_.run(); });
    make_device(options);
  }
  ~Rig() {
    device_.reset();
    // Let the device's close (EndSession) run before the emulator goes.
    std::this_thread::sleep_for(50ms);
    work_.reset();
    io_.stop();
    io_thread_.join();
  }

  drivers::IppdmeDevice& device() { return *device_; }
  test::IppdmeEmulatorThread& emulator() { return *emulator_; }
  CapturedLog& log() { return log_; }

  template <class T, class Initiate>
  Result<T> bounded(Initiate initiate, const char* what, std::chrono::milliseconds limit = 20000ms) {
    auto promise = std::make_shared<std::promise<Result<T>>>();
    auto future = promise->get_future();
    initiate(drivers::Handler<T>([promise](Result<T> r) { promise->set_value(std::move(r)); }));
    if (future.wait_for(limit) != std::future_status::ready)
      return drivers::make_error(DeviceError::timeout, std::string(what) + " never completed");
    return future.get();
  }

  Result<void> open() { return bounded<void>([&](auto h) { device_->open(h); }, "open"); }
  Result<Vec3> home() { return bounded<Vec3>([&](auto h) { device_->home(h); }, "home"); }
  Result<Vec3> move(Vec3 p, double feed = 3000) {
    return bounded<Vec3>([&](auto h) { device_->move_to(p, feed, h); }, "move");
  }
  Result<ProbeOutcome> probe(Vec3 p, double feed = 300) {
    return bounded<ProbeOutcome>([&](auto h) { device_->probe(p, feed, h); }, "probe");
  }
  Result<void> clear_alarm() { return bounded<void>([&](auto h) { device_->clear_alarm(h); }, "clear_alarm"); }
  Result<std::vector<drivers::ScanPoint>> scan(const drivers::ContourScanRequest& q) {
    return bounded<std::vector<drivers::ScanPoint>>([&](auto h) { device_->scan_contour(q, h); }, "scan");
  }
  Result<drivers::DeviceStatus> status() {
    return bounded<drivers::DeviceStatus>([&](auto h) { device_->query_status(h); }, "status");
  }

  /// Open and home, failing the test on an error.
  void ready() {
    auto opened = open();
    ASSERT_TRUE(opened) << opened.error().message;
    auto homed = home();
    ASSERT_TRUE(homed) << homed.error().message;
  }

  /// Up to the clearance height, across, down to `start`, then probe toward `target`.
  Result<ProbeOutcome> probe_from(Vec3 start, Vec3 target, double feed = 300) {
    auto s = status();
    if (!s) return s.error();
    const Vec3 here = s->position;
    for (const Vec3& p : {Vec3{here.x, here.y, k_clearance_z}, Vec3{start.x, start.y, k_clearance_z}, start})
      if (auto m = move(p); !m) return m.error();
    return probe(target, feed);
  }

private:
  void make_device(const drivers::IppdmeOptions& options) {
    device_ = std::make_unique<drivers::IppdmeDevice>(io_.get_executor(), options, log_.logger);
  }

  CapturedLog log_;
  std::unique_ptr<test::IppdmeEmulatorThread> emulator_;
  boost::asio::io_context io_;
  boost::asio::executor_work_guard<boost::asio::io_context::executor_type> work_;
  std::thread io_thread_;
  std::unique_ptr<drivers::IppdmeDevice> device_;
};

Vec3 direction(double theta_deg, double phi_deg) {
  const double t = theta_deg * M_PI / 180, p = phi_deg * M_PI / 180;
  return {std::sin(t) * std::cos(p), std::sin(t) * std::sin(p), std::cos(t)};
}

Vec3 along(Vec3 d, double mm) {
  return {test::k_sphere_centre.x + d.x * mm, test::k_sphere_centre.y + d.y * mm, test::k_sphere_centre.z + d.z * mm};
}

/// Probes the sphere from directions all around its upper half; each hit
/// is a ball centre: on the sphere of radius R + r, to the tessellation,
/// and (`on_the_line`: the ball the server has) where the probe line meets it.
void probe_sphere(Rig& rig, double stylus_radius = test::k_stylus_radius_mm, bool on_the_line = true) {
  const double truth = test::k_sphere_radius_mm + stylus_radius;
  double worst = 0;
  for (double theta : {20.0, 55.0, 90.0})
    for (double phi : {0.0, 100.0, 230.0}) {
      const Vec3 d = direction(theta, phi);
      auto hit = rig.probe_from(along(d, truth + 8), along(d, truth - 8));
      ASSERT_TRUE(hit) << hit.error().message;
      ASSERT_TRUE(hit->touched) << "theta " << theta << " phi " << phi;
      worst = std::max(worst, on_the_line ? distance(hit->position, along(d, truth))
                                          : std::abs(distance(hit->position, test::k_sphere_centre) - truth));
    }
  EXPECT_LT(worst, 2 * sim::k_primitive_tolerance_mm + 1e-6);
  ::testing::Test::RecordProperty("worst_hit_error_um", std::to_string(worst * 1000));
}

// --- session ------------------------------------------------------------------

using test::RawClient;

TEST(IppdmeDevice, OpensASessionHomesAndEndsItOnClose) {
  Rig rig;
  auto opened = rig.open();
  ASSERT_TRUE(opened) << opened.error().message;
  EXPECT_EQ(rig.device().server_version(), "1.4.3");
  EXPECT_NE(rig.device().info().name.find("127.0.0.1:" + std::to_string(rig.emulator().port())), std::string::npos);
  auto homed = rig.home();
  ASSERT_TRUE(homed) << homed.error().message;
  EXPECT_EQ(*homed, (Vec3{-100, -100, 200}));
  auto status = rig.status();
  ASSERT_TRUE(status);
  EXPECT_TRUE(status->homed);
  EXPECT_EQ(status->state, drivers::DeviceState::idle);
  rig.device().close();
  std::this_thread::sleep_for(200ms);
  // EndSession on close: a new client starts a session without ending one.
  RawClient next(rig.emulator().port());
  ASSERT_TRUE(next.ok());
  next.send("00001 StartSession()");
  const auto lines = next.read_until("00001 %");
  ASSERT_FALSE(lines.empty());
  EXPECT_EQ(lines.back(), "00001 %") << lines.back();
}

TEST(IppdmeDevice, EndsASessionAPreviousClientLeftOpen) {
  Rig rig;
  {
    RawClient previous(rig.emulator().port());
    ASSERT_TRUE(previous.ok());
    previous.send("00001 StartSession()");
    ASSERT_EQ(previous.read_until("00001 %").back(), "00001 %");
  }  // gone without EndSession
  auto opened = rig.open();
  ASSERT_TRUE(opened) << opened.error().message;
  auto homed = rig.home();
  EXPECT_TRUE(homed) << homed.error().message;
}

TEST(IppdmeDevice, EndsASessionAPreviousClientLeftOpenInTheErrorState) {
  Rig rig;
  {
    RawClient previous(rig.emulator().port());
    ASSERT_TRUE(previous.ok());
    previous.send("00001 StartSession()");
    ASSERT_EQ(previous.read_until("00001 %").back(), "00001 %");
    previous.send("00002 GoTo(X(10))");  // before Home(): error 0508, severity 3
    const auto refused = previous.read_until("00002 !");
    ASSERT_FALSE(refused.empty());
    ASSERT_NE(refused.back().find("0508"), std::string::npos) << refused.back();
  }  // gone without ClearAllErrors or EndSession: the server refuses EndSession with 0514
  auto opened = rig.open();
  ASSERT_TRUE(opened) << opened.error().message;
  auto homed = rig.home();
  EXPECT_TRUE(homed) << homed.error().message;
}

TEST(IppdmeDevice, AServerWithoutGetDMEVersionIsA14Server) {
  auto o = emulator_options();
  o.version = "1.4";
  Rig rig(o);
  auto opened = rig.open();
  ASSERT_TRUE(opened) << opened.error().message;
  EXPECT_EQ(rig.device().server_version(), "1.4");
  // The 0501 was cleared: the machine works.
  EXPECT_TRUE(rig.home());
}

// --- motion and points ----------------------------------------------------------

TEST(IppdmeDevice, PtMeasGivesBallCentresOnThePart) {
  Rig rig;
  rig.ready();
  probe_sphere(rig);
}

TEST(IppdmeDevice, HitsAreCompensatedWithTheRadiusTheServerReports) {
  // The server's ball is 1.5 mm; the daemon is configured for 1 mm. The hit
  // comes back as the centre of a 1 mm ball touching the same surface point,
  // so the daemon's compensation with 1 mm yields the server's surface
  // (moved along the facet's normal there, not along the probe line).
  auto machine = test::IppdmeEmulatorThread::default_machine();
  machine.stylus_radius_mm = 1.5;
  Rig rig(emulator_options(), machine);
  rig.ready();
  probe_sphere(rig, 1.0, false);
  EXPECT_NE(rig.log().str().find("ER(1.5)"), std::string::npos) << rig.log().str();
}

TEST(IppdmeDevice, ASurfaceNotFoundIsAMissAndTheNextProbeWorks) {
  Rig rig;
  rig.ready();
  // Far from the sphere: nothing between start and target.
  auto miss = rig.probe_from({20, 20, 30}, {40, 20, 30});
  ASSERT_TRUE(miss) << miss.error().message;
  EXPECT_FALSE(miss->touched);
  EXPECT_LT(distance(miss->position, {40, 20, 30}), 1e-6);
  // A long miss is probed in several PtMeas (Search is at most 100 mm on
  // this server): it still ends at the target.
  auto long_miss = rig.probe_from({-90, -90, 10}, {-90, 200, 10}, 3000);
  ASSERT_TRUE(long_miss) << long_miss.error().message;
  EXPECT_FALSE(long_miss->touched);
  EXPECT_LT(distance(long_miss->position, {-90, 200, 10}), 1e-6);
  const double truth = test::k_sphere_radius_mm + test::k_stylus_radius_mm;
  auto hit = rig.probe_from(along({1, 0, 0}, truth + 5), along({1, 0, 0}, truth - 5));
  ASSERT_TRUE(hit) << hit.error().message;
  EXPECT_TRUE(hit->touched);
}

TEST(IppdmeDevice, AnUnexpectedHitOnGoToStopsBacksOffAndSaysWhere) {
  Rig rig;
  rig.ready();
  ASSERT_TRUE(rig.move({110, 150, k_clearance_z}));
  ASSERT_TRUE(rig.move({110, 150, 25}));
  // Straight through the sphere.
  auto crash = rig.move({190, 150, 25});
  ASSERT_FALSE(crash);
  EXPECT_EQ(crash.error().code, DeviceError::probe_in_contact);
  const std::string& m = crash.error().message;
  EXPECT_NE(m.find("met the part at"), std::string::npos) << m;
  EXPECT_NE(m.find("1001"), std::string::npos) << m;
  EXPECT_NE(m.find("backed off"), std::string::npos) << m;
  EXPECT_NE(m.find("127.0.0.1:" + std::to_string(rig.emulator().port())), std::string::npos) << m;
  // It stopped at the contact (x = 150 - 26) and backed off toward where it came from.
  auto s = rig.status();
  ASSERT_TRUE(s);
  EXPECT_NEAR(s->position.x, 150 - 26 - 2, 0.05);
  // Nothing else is in the way: the machine moves on.
  auto away = rig.move({110, 150, 25});
  EXPECT_TRUE(away) << away.error().message;
}

TEST(IppdmeDevice, AProbeShorterThanAPtMeasCanSearchNeverBacksIntoThePart) {
  // A PtMeas searches at least r + the server's least Search (1.1 mm here)
  // from its approach point; a shorter probe move (the daemon's guarded
  // legs make them) must not start by backing away from the stylus. Once
  // such a back-away met the part and left the stylus stuck in contact:
  // every later PtMeas failed with 1001 (the handle scan stopped at z = 37.7).
  Rig rig;
  rig.ready();
  const double truth = test::k_sphere_radius_mm + test::k_stylus_radius_mm;
  for (const Vec3 d : {Vec3{1, 0, 0}, direction(55, 100), direction(20, 230)}) {
    // In free air it ends at its target, a miss.
    auto free = rig.probe_from(along(d, truth + 3), along(d, truth + 2.4));
    ASSERT_TRUE(free) << free.error().message;
    EXPECT_FALSE(free->touched);
    EXPECT_LT(distance(free->position, along(d, truth + 2.4)), 1e-6);
    // 0.4 mm off the surface, 0.8 mm toward it: the part stops it, the stylus
    // backs off, and says where.
    auto met = rig.probe_from(along(d, truth + 0.4), along(d, truth - 0.4));
    ASSERT_FALSE(met);
    EXPECT_EQ(met.error().code, DeviceError::probe_in_contact);
    EXPECT_NE(met.error().message.find("backed off"), std::string::npos) << met.error().message;
    auto s = rig.status();
    ASSERT_TRUE(s);
    EXPECT_GT(distance(s->position, test::k_sphere_centre), truth + 0.1);
    // Not stuck: a regular probe from there measures the sphere.
    auto hit = rig.probe(along(d, truth - 5));
    ASSERT_TRUE(hit) << hit.error().message;
    EXPECT_TRUE(hit->touched);
    EXPECT_NEAR(distance(hit->position, test::k_sphere_centre), truth, 2 * sim::k_primitive_tolerance_mm + 1e-6);
  }
}

TEST(IppdmeDevice, ATargetOutsideTheMachineIsRefusedWith1008) {
  // The driver's envelope is wider than the machine's: the server refuses.
  Rig rig(emulator_options(), test::IppdmeEmulatorThread::default_machine(),
          [](drivers::IppdmeOptions& o) { o.envelope.max.x = 400; });
  rig.ready();
  auto out = rig.move({350, 0, 150});
  ASSERT_FALSE(out);
  EXPECT_EQ(out.error().code, DeviceError::outside_envelope);
  EXPECT_NE(out.error().message.find("1008"), std::string::npos) << out.error().message;
  // Severity 3: nothing moves until the operator clears it.
  auto refused = rig.move({0, 0, 150});
  ASSERT_FALSE(refused);
  ASSERT_TRUE(rig.clear_alarm());
  EXPECT_TRUE(rig.move({0, 0, 150}));
}

TEST(IppdmeDevice, AProbeFromHomeAtTheEnvelopesCornerIsNotRefused) {
  // Home is the corner (-100, -100, 200) of both envelopes. The server finds
  // PtMeas's approach point from the nominal point and IJK as sent, each
  // rounded to the wire's 1e-6: from the corner, that rounding alone once put
  // the approach point outside the machine (1008) for most directions.
  Rig rig;
  rig.ready();
  for (const Vec3 target : {Vec3{-37.3, -81.7, 151.1}, Vec3{10.123457, -99.5, 120.777777}, Vec3{-99.9, 40.2, 60.3}}) {
    auto homed = rig.home();
    ASSERT_TRUE(homed) << homed.error().message;
    ASSERT_EQ(*homed, (Vec3{-100, -100, 200}));
    auto out = rig.probe(target, 3000);
    ASSERT_TRUE(out) << "to (" << target.x << ", " << target.y << ", " << target.z << "): " << out.error().message;
    EXPECT_FALSE(out->touched);
    EXPECT_LT(distance(out->position, target), 1e-3);
  }
}

// --- tools and properties ---------------------------------------------------------

TEST(IppdmeDevice, ChangesToTheConfiguredToolAndSetsItsProperties) {
  Rig rig(emulator_options(), test::IppdmeEmulatorThread::default_machine(),
          [](drivers::IppdmeOptions& o) { o.tool = "ScanProbe"; });
  rig.ready();
  const std::string log = rig.log().str();
  EXPECT_NE(log.find("tools: TouchProbe, ScanProbe"), std::string::npos) << log;
  EXPECT_NE(log.find("tool \"ScanProbe\" active"), std::string::npos) << log;
  EXPECT_NE(log.find("Tool.PtMeasPar.Approach 5"), std::string::npos) << log;
  EXPECT_NE(log.find("Tool.PtMeasPar.Speed 5"), std::string::npos) << log;
}

TEST(IppdmeDevice, AToolTheServerLacksFailsOpenNamingItsTools) {
  Rig rig(emulator_options(), test::IppdmeEmulatorThread::default_machine(),
          [](drivers::IppdmeOptions& o) { o.tool = "Laser"; });
  auto opened = rig.open();
  ASSERT_FALSE(opened);
  EXPECT_EQ(opened.error().code, DeviceError::rejected);
  EXPECT_NE(opened.error().message.find("\"Laser\" not found"), std::string::npos) << opened.error().message;
  EXPECT_NE(opened.error().message.find("TouchProbe, ScanProbe"), std::string::npos) << opened.error().message;
}

TEST(IppdmeDevice, AClampedPropertyIsLoggedWithTheValueUsed) {
  // 3000 mm/min is 50 mm/s; this server probes at 25 mm/s at most.
  Rig rig(emulator_options(), test::IppdmeEmulatorThread::default_machine(),
          [](drivers::IppdmeOptions& o) { o.touch_feed_mm_per_min = 3000; });
  rig.ready();
  const std::string log = rig.log().str();
  EXPECT_NE(log.find("SetProp(Tool.PtMeasPar.Speed(50)) was clamped"), std::string::npos) << log;
  EXPECT_NE(log.find("the server uses 25"), std::string::npos) << log;
  EXPECT_NE(log.find("0504"), std::string::npos) << log;
  // Probing at that feed again does not log it again.
  const double truth = test::k_sphere_radius_mm + test::k_stylus_radius_mm;
  ASSERT_TRUE(rig.probe_from(along({1, 0, 0}, truth + 5), along({1, 0, 0}, truth - 5), 3000));
  ASSERT_TRUE(rig.probe_from(along({0, 1, 0}, truth + 5), along({0, 1, 0}, truth - 5), 3000));
  // Once per limit: other values beyond it are capped at it without asking
  // (as the daemon's long probe lines ask for a Search past the server's Max).
  ASSERT_TRUE(rig.probe_from(along({-1, 0, 0}, truth + 5), along({-1, 0, 0}, truth - 5), 6000));
  ASSERT_TRUE(rig.probe_from(along({0, -1, 0}, truth + 5), along({0, -1, 0}, truth - 5), 300));
  ASSERT_TRUE(rig.probe_from(along({0, 0, 1}, truth + 5), along({0, 0, 1}, truth - 5), 4500));
  const std::string after = rig.log().str();
  std::size_t count = 0;
  for (auto at = after.find("was clamped"); at != std::string::npos; at = after.find("was clamped", at + 1)) ++count;
  EXPECT_EQ(count, 1u) << after;
}

// --- transactions, markers, errors ---------------------------------------------------

TEST(IppdmeDevice, WorksWithTheQuirksOfOtherServers) {
  // LF line ends, a point's items in another order, unquoted error strings,
  // E0000 reports between the lines, and a server that takes 20 ms to '&'
  // and refuses (0008) any command sent before it: each is handled.
  auto o = emulator_options();
  o.quirks = sim::parse_ippdme_quirks("lf,reordered,unquoted,events,slow-ack");
  Rig rig(o);
  rig.ready();
  probe_sphere(rig);
  auto miss = rig.probe_from({20, 20, 30}, {40, 20, 30});
  ASSERT_TRUE(miss) << miss.error().message;
  EXPECT_FALSE(miss->touched);  // an unquoted Error(2, 1006, PtMeas, Surface not found) is a miss
  const std::string log = rig.log().str();
  EXPECT_EQ(log.find("0008"), std::string::npos) << log;
  EXPECT_NE(log.find("event: Z("), std::string::npos) << "no E0000 report was seen: " << log;
}

TEST(IppdmeDevice, ASeverity2ErrorFailsTheOperationAndNeedsClearing) {
  // The 40th command the server takes raises E0000 ! Error(2, 0006, ...).
  sim::FaultSpec faults;
  faults.alarm_at_command = 40;
  Rig rig(emulator_options(faults));
  rig.ready();
  std::optional<drivers::Error> failure;
  const double truth = test::k_sphere_radius_mm + test::k_stylus_radius_mm;
  for (int i = 0; i < 20 && !failure; ++i) {
    const Vec3 d = direction(90, 18.0 * i);
    auto hit = rig.probe_from(along(d, truth + 5), along(d, truth - 5));
    if (!hit) failure = hit.error();
  }
  ASSERT_TRUE(failure) << "the fault never struck";
  EXPECT_EQ(failure->code, DeviceError::alarm);
  EXPECT_NE(failure->message.find("127.0.0.1:" + std::to_string(rig.emulator().port())), std::string::npos)
      << failure->message;
  EXPECT_NE(failure->message.find("0006"), std::string::npos) << failure->message;
  EXPECT_NE(failure->message.find("severity 2"), std::string::npos) << failure->message;
  // Nothing moves until it is cleared.
  auto refused = rig.move({0, 0, k_clearance_z});
  ASSERT_FALSE(refused);
  EXPECT_EQ(refused.error().code, DeviceError::alarm);
  auto s = rig.status();
  ASSERT_TRUE(s);
  EXPECT_EQ(s->state, drivers::DeviceState::alarm);
  ASSERT_TRUE(rig.clear_alarm());
  auto hit = rig.probe_from(along({-1, 0, 0}, truth + 5), along({-1, 0, 0}, truth - 5));
  ASSERT_TRUE(hit) << hit.error().message;
  EXPECT_TRUE(hit->touched);
}

TEST(IppdmeDevice, StopAbortsTheMotionAndClearsTheServersError) {
  Rig rig;
  rig.ready();
  ASSERT_TRUE(rig.move({-90, -90, 10}));
  // 290 mm at 0.5 mm/s (the server's slowest): 580 s of machine time, 1.2 s here.
  auto promise = std::make_shared<std::promise<Result<ProbeOutcome>>>();
  auto future = promise->get_future();
  rig.device().probe({-90, 200, 10}, 30, [promise](Result<ProbeOutcome> r) { promise->set_value(std::move(r)); });
  std::this_thread::sleep_for(300ms);
  rig.device().stop();
  ASSERT_EQ(future.wait_for(5s), std::future_status::ready);
  auto stopped = future.get();
  ASSERT_FALSE(stopped);
  EXPECT_EQ(stopped.error().code, DeviceError::stopped);
  // It stopped part-way, and the server takes commands again (AbortE, its %, ClearAllErrors).
  auto s = rig.status();
  ASSERT_TRUE(s);
  EXPECT_GT(s->position.y, -90);
  EXPECT_LT(s->position.y, 200);
  auto moved = rig.move({-90, -90, 10});
  EXPECT_TRUE(moved) << moved.error().message;
}

TEST(IppdmeDevice, ADroppedLinkFailsWithDisconnectedAndClearAlarmReconnects) {
  sim::FaultSpec faults;
  faults.disconnect_after_commands = 45;
  faults.reconnect_after_s = 0.001;
  Rig rig(emulator_options(faults));
  rig.ready();
  std::optional<drivers::Error> failure;
  const double truth = test::k_sphere_radius_mm + test::k_stylus_radius_mm;
  for (int i = 0; i < 20 && !failure; ++i) {
    const Vec3 d = direction(90, 18.0 * i);
    auto hit = rig.probe_from(along(d, truth + 5), along(d, truth - 5));
    if (!hit) failure = hit.error();
  }
  ASSERT_TRUE(failure) << "the link never dropped";
  EXPECT_TRUE(failure->code == DeviceError::disconnected || failure->code == DeviceError::timeout) << failure->message;
  EXPECT_NE(failure->message.find("127.0.0.1:" + std::to_string(rig.emulator().port())), std::string::npos)
      << failure->message;
  std::this_thread::sleep_for(100ms);
  auto cleared = rig.clear_alarm();
  ASSERT_TRUE(cleared) << cleared.error().message;
  auto hit = rig.probe_from(along({-1, 0, 0}, truth + 5), along({-1, 0, 0}, truth - 5));
  ASSERT_TRUE(hit) << hit.error().message;
  EXPECT_TRUE(hit->touched);
}

TEST(IppdmeDevice, APeerThatIsNotAnIppServerFailsOpenWithAProtocolError) {
  const int listener = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  ::inet_pton(AF_INET, "127.0.0.1", &a.sin_addr);
  ASSERT_EQ(::bind(listener, reinterpret_cast<sockaddr*>(&a), sizeof a), 0);
  ASSERT_EQ(::listen(listener, 1), 0);
  socklen_t length = sizeof a;
  ::getsockname(listener, reinterpret_cast<sockaddr*>(&a), &length);
  const int port = ntohs(a.sin_port);
  std::atomic<bool> done{false};
  std::thread peer([&] {
    const int client = ::accept(listener, nullptr, nullptr);
    const std::string garbage = "garbage\r\n";
    while (!done && ::send(client, garbage.data(), garbage.size(), MSG_NOSIGNAL) > 0) std::this_thread::sleep_for(1ms);
    ::close(client);
  });
  {
    Rig rig(device_options(port));
    auto opened = rig.open();
    ASSERT_FALSE(opened);
    EXPECT_EQ(opened.error().code, DeviceError::protocol);
    EXPECT_NE(opened.error().message.find("127.0.0.1:" + std::to_string(port)), std::string::npos)
        << opened.error().message;
    EXPECT_NE(opened.error().message.find("'garbage'"), std::string::npos) << opened.error().message;
  }
  done = true;
  peer.join();
  ::close(listener);
}

TEST(IppdmeDevice, NothingListeningFailsOpenNamingHostAndPort) {
  const int s = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  ::inet_pton(AF_INET, "127.0.0.1", &a.sin_addr);
  ASSERT_EQ(::bind(s, reinterpret_cast<sockaddr*>(&a), sizeof a), 0);
  socklen_t length = sizeof a;
  ::getsockname(s, reinterpret_cast<sockaddr*>(&a), &length);
  const int port = ntohs(a.sin_port);
  ::close(s);  // nothing listens there now
  Rig rig(device_options(port));
  auto opened = rig.open();
  ASSERT_FALSE(opened);
  EXPECT_EQ(opened.error().code, DeviceError::disconnected);
  EXPECT_NE(opened.error().message.find("127.0.0.1:" + std::to_string(port)), std::string::npos) << opened.error().message;
  // Operations before a successful open say so.
  auto moved = rig.move({0, 0, 100});
  ASSERT_FALSE(moved);
  EXPECT_EQ(moved.error().code, DeviceError::not_open);
}


// --- scanning ---------------------------------------------------------------------

/// A touch on the sphere's equator from +x, then a scan of the equator from it.
void scan_equator(Rig& rig) {
  ASSERT_TRUE(rig.device().can_scan_contours());
  const double truth = test::k_sphere_radius_mm + test::k_stylus_radius_mm;
  auto touch = rig.probe_from(along({1, 0, 0}, truth + 5), along({1, 0, 0}, truth - 5));
  ASSERT_TRUE(touch) << touch.error().message;
  ASSERT_TRUE(touch->touched);
  ASSERT_TRUE(rig.move(along({1, 0, 0}, truth + 5)));  // where the scan's start touch approaches from
  drivers::ContourScanRequest q;
  q.start = touch->position;
  q.start_normal = {1, 0, 0};
  q.plane_normal = {0, 0, 1};
  q.direction = {0, 1, 0};
  q.step_mm = 1;
  q.feed_mm_per_min = 1200;
  auto points = rig.scan(q);
  ASSERT_TRUE(points) << points.error().message;
  double worst = 0;
  for (const auto& p : *points) {
    worst = std::max(worst, std::abs(distance(p.position, test::k_sphere_centre) - truth));
    EXPECT_NEAR(p.position.z, test::k_sphere_centre.z, 1e-3);
  }
  EXPECT_LT(worst, 2 * sim::k_primitive_tolerance_mm + 1e-6);
  EXPECT_NEAR(static_cast<double>(points->size()), 2 * M_PI * truth, 4);  // a point a mm, once around
  EXPECT_LT(distance(points->front().position, touch->position), 0.01);
  EXPECT_LT(distance(points->back().position, touch->position), 2.0);
  EXPECT_GT(points->at(3).position.y, test::k_sphere_centre.y);  // it went the way asked
  // The stylus moves on from where the scan left it.
  EXPECT_TRUE(rig.move({points->back().position.x + 10, points->back().position.y, 60}));
}

TEST(IppdmeDevice, ScansAContourInThe143Form) {
  Rig rig(emulator_options(), test::IppdmeEmulatorThread::default_machine(), [](drivers::IppdmeOptions& o) {
    o.tool = "ScanProbe";
    o.scanning = true;
  });
  rig.ready();
  scan_equator(rig);
}

TEST(IppdmeDevice, ScansAContourInThe14FormWhenTheServerIs14) {
  auto e = emulator_options();
  e.version = "1.4";
  Rig rig(e, test::IppdmeEmulatorThread::default_machine(), [](drivers::IppdmeOptions& o) {
    o.tool = "ScanProbe";
    o.scanning = true;
  });
  rig.ready();
  scan_equator(rig);
}

TEST(IppdmeDevice, AToolThatCannotScanFallsBackToTouches) {
  Rig rig(emulator_options(), test::IppdmeEmulatorThread::default_machine(),
          [](drivers::IppdmeOptions& o) { o.scanning = true; });  // the TouchProbe stays active
  rig.ready();
  ASSERT_TRUE(rig.device().can_scan_contours());
  drivers::ContourScanRequest q;
  q.start = along({1, 0, 0}, 26);
  q.start_normal = {1, 0, 0};
  q.plane_normal = {0, 0, 1};
  q.direction = {0, 1, 0};
  ASSERT_TRUE(rig.move({181, 150, k_clearance_z}));
  ASSERT_TRUE(rig.move(along({1, 0, 0}, 31)));
  auto refused = rig.scan(q);
  ASSERT_FALSE(refused);
  EXPECT_EQ(refused.error().code, DeviceError::unsupported);
  EXPECT_NE(refused.error().message.find("0508"), std::string::npos) << refused.error().message;
  EXPECT_FALSE(rig.device().can_scan_contours());
  // And touches go on.
  auto hit = rig.probe(along({1, 0, 0}, 21));
  ASSERT_TRUE(hit) << hit.error().message;
  EXPECT_TRUE(hit->touched);
}

}  // namespace
}  // namespace lamina
