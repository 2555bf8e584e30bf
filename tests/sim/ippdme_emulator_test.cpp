// The I++ DME server as a client that is not Lamina's sees it: a raw TCP
// client sends command lines and reads what comes back.

#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "drivers/ippdme_parser.hpp"
#include "sim/primitives.hpp"
#include "tests/sim/ippdme_emulator_fixture.hpp"

namespace lamina {
namespace {

using drivers::Vec3;
namespace ippdme = drivers::ippdme;
using namespace std::chrono_literals;

sim::IppdmeEmulatorOptions options(double time_scale = 1000) {
  sim::IppdmeEmulatorOptions o;
  o.time_scale = time_scale;
  return o;
}

/// A session with a raw client: each call sends one command and returns
/// every line up to its end (`%` or an error of severity 2 or more).
class Session {
public:
  explicit Session(int port) : client_(port) {}
  bool ok() const { return client_.ok(); }
  test::RawClient& client() { return client_; }

  std::vector<std::string> run(const std::string& command) {
    char tag[8];
    std::snprintf(tag, sizeof tag, "%05d", next_++);
    client_.send(std::string(tag) + " " + command);
    return client_.read_until_end(tag);
  }
  /// Runs `command`; success when it ended with its '%'.
  ::testing::AssertionResult ok(const std::string& command) {
    const auto lines = run(command);
    const std::string done = tag_of(next_ - 1) + " %";
    if (!lines.empty() && lines.back() == done) return ::testing::AssertionSuccess();
    return ::testing::AssertionFailure() << command << " ended with '" << (lines.empty() ? "" : lines.back()) << "'";
  }
  /// Runs `command`; its first data line without the tag ("# ..."), or "".
  std::string data(const std::string& command) {
    for (const auto& l : run(command))
      if (l.size() > 6 && l.compare(6, 1, "#") == 0) return l.substr(6);
    return "";
  }
  /// StartSession, Home, OnPtMeasReport(X(),Y(),Z(),IJK(),ER()).
  void start() {
    ASSERT_TRUE(ok("StartSession()"));
    ASSERT_TRUE(ok("Home()"));
    ASSERT_TRUE(ok("OnPtMeasReport(X(),Y(),Z(),IJK(),ER())"));
  }
  static std::string tag_of(int n) {
    char tag[8];
    std::snprintf(tag, sizeof tag, "%05d", n);
    return tag;
  }
  int last() const { return next_ - 1; }

private:
  test::RawClient client_;
  int next_ = 1;
};

/// The error of a response line, if it is one.
std::optional<ippdme::ErrorReport> error_of(const std::string& line) {
  auto r = ippdme::parse_response_line(line);
  if (!r || r->marker != ippdme::Marker::error) return std::nullopt;
  return r->error;
}

std::optional<ippdme::PointData> point_of(const std::vector<std::string>& lines) {
  for (const auto& l : lines) {
    auto r = ippdme::parse_response_line(l);
    if (r && r->marker == ippdme::Marker::data)
      if (auto p = ippdme::parse_point(r->data)) return p;
  }
  return std::nullopt;
}

double distance(Vec3 a, Vec3 b) { return std::hypot(a.x - b.x, a.y - b.y, a.z - b.z); }

TEST(IppdmeEmulator, TwoCommandsInOneReadAreAProtocolError) {
  test::IppdmeEmulatorThread server(options());
  test::RawClient client(server.port());
  ASSERT_TRUE(client.ok());
  client.send("00001 StartSession()\r\n00002 GetDMEVersion()");  // one write, one read
  const auto lines = client.read_until("E0000");
  ASSERT_FALSE(lines.empty());
  auto e = error_of(lines.back());
  ASSERT_TRUE(e) << lines.back();
  EXPECT_EQ(e->severity, 3);
  EXPECT_EQ(e->code, 8);
  // Neither was taken, and the server is in its error state until cleared.
  for (const auto& l : lines) EXPECT_FALSE(l.starts_with("00001") || l.starts_with("00002")) << l;
  client.send("00003 StartSession()");
  const auto refused = client.read_until_end("00003");
  ASSERT_TRUE(error_of(refused.back()));
  EXPECT_EQ(error_of(refused.back())->code, 514);
  client.send("00004 ClearAllErrors()");
  EXPECT_EQ(client.read_until_end("00004").back(), "00004 %");
  client.send("00005 StartSession()");
  EXPECT_EQ(client.read_until_end("00005").back(), "00005 %");
}

TEST(IppdmeEmulator, SessionRules) {
  test::IppdmeEmulatorThread server(options());
  {
    Session s(server.port());
    ASSERT_TRUE(s.ok());
    auto none = s.run("EndSession()");  // none is open
    ASSERT_TRUE(error_of(none.back()));
    EXPECT_EQ(error_of(none.back())->code, 508);
    ASSERT_EQ(s.run("ClearAllErrors()").back(), "00002 %");
    auto before = s.run("Home()");  // no session
    EXPECT_EQ(error_of(before.back())->code, 508);
    s.run("ClearAllErrors()");
    ASSERT_EQ(s.run("StartSession()").back(), "00005 %");
    auto twice = s.run("StartSession()");
    EXPECT_EQ(error_of(twice.back())->code, 8);
    s.run("ClearAllErrors()");
    auto version = s.run("GetDMEVersion()");
    ASSERT_GE(version.size(), 3u);
    EXPECT_EQ(ippdme::parse_dme_version(version[1].substr(8)), "1.4.3") << version[1];
    EXPECT_EQ(error_of(s.run("Frobnicate()").back())->code, 501);
  }
  // The session outlives its client, and so does the error state (the
  // unsupported command): the next client must clear it and end the session.
  Session next(server.port());
  EXPECT_EQ(error_of(next.run("StartSession()").back())->code, 514);
  ASSERT_TRUE(next.ok("ClearAllErrors()"));
  EXPECT_EQ(error_of(next.run("StartSession()").back())->code, 8);
}

TEST(IppdmeEmulator, PtMeasHitsThePartWithItsNormalAndBallRadius) {
  test::IppdmeEmulatorThread server(options());
  Session s(server.port());
  s.start();
  const double r = test::k_stylus_radius_mm, big = test::k_sphere_radius_mm;
  for (const Vec3 d : {Vec3{1, 0, 0}, Vec3{0, -1, 0}, Vec3{0.6, 0, 0.8}}) {
    // The nominal point on the sphere, approached along its normal.
    const Vec3 nominal{150 + big * d.x, 150 + big * d.y, 25 + big * d.z};
    ASSERT_TRUE(s.ok("GoTo(Z(100))"));
    char command[200];
    std::snprintf(command, sizeof command, "GoTo(X(%g),Y(%g),Z(%g))", nominal.x + 10 * d.x, nominal.y + 10 * d.y,
                  std::max(nominal.z + 10 * d.z, 100.0));
    s.run(command);
    std::snprintf(command, sizeof command, "PtMeas(X(%g),Y(%g),Z(%g),IJK(%g,%g,%g))", nominal.x, nominal.y, nominal.z,
                  d.x, d.y, d.z);
    const auto lines = s.run(command);
    ASSERT_EQ(lines.back(), Session::tag_of(s.last()) + " %") << lines.back();
    auto p = point_of(lines);
    ASSERT_TRUE(p);
    const Vec3 centre{150 + (big + r) * d.x, 150 + (big + r) * d.y, 25 + (big + r) * d.z};
    EXPECT_LT(distance(p->centre, centre), 2 * sim::k_primitive_tolerance_mm + 1e-6);
    // The facet's normal: within the tessellation's angle (2 um on R 25: 0.025 rad) of the sphere's.
    ASSERT_TRUE(p->normal);
    EXPECT_LT(distance(*p->normal, d), 0.025);
    EXPECT_EQ(p->radius, r);
    // Retract 2 (the default) along IJK from the contact.
    auto at = point_of(s.run("Get(X(),Y(),Z())"));
    ASSERT_TRUE(at);
    EXPECT_LT(distance(at->centre, {centre.x + 2 * d.x, centre.y + 2 * d.y, centre.z + 2 * d.z}), 0.01);
  }
}

TEST(IppdmeEmulator, RefusesAsAControllerDoes) {
  test::IppdmeEmulatorThread server(options());
  Session s(server.port());
  ASSERT_EQ(s.run("StartSession()").back(), "00001 %");
  // Motion before Home.
  EXPECT_EQ(error_of(s.run("GoTo(X(0),Y(0),Z(100))").back())->code, 508);
  s.run("ClearAllErrors()");
  s.run("Home()");
  // Outside the machine.
  auto outside = s.run("GoTo(X(500),Y(0),Z(100))");
  EXPECT_EQ(error_of(outside.back())->code, 1008);
  EXPECT_EQ(error_of(outside.back())->severity, 3);
  // Until ClearAllErrors, nothing else.
  EXPECT_EQ(error_of(s.run("Get(X(),Y(),Z())").back())->code, 514);
  s.run("ClearAllErrors()");
  // A miss: surface not found, and the stylus waits at the end of search.
  s.run("GoTo(X(20),Y(20),Z(30))");
  auto miss = s.run("PtMeas(X(30),Y(20),Z(30),IJK(-1,0,0))");
  ASSERT_TRUE(error_of(miss.back()));
  EXPECT_EQ(error_of(miss.back())->code, 1006);
  EXPECT_EQ(error_of(miss.back())->severity, 2);
  s.run("ClearAllErrors()");
  auto at = point_of(s.run("Get(X(),Y(),Z())"));
  ASSERT_TRUE(at);
  EXPECT_LT(distance(at->centre, {35, 20, 30}), 1e-6);  // nominal - Search (5) along IJK
  // A GoTo through the part stops at the contact with an illegal touch.
  s.run("GoTo(Z(100))");
  s.run("GoTo(X(110),Y(150),Z(100))");
  s.run("GoTo(Z(25))");
  auto crash = s.run("GoTo(X(190))");
  ASSERT_TRUE(error_of(crash.back()));
  EXPECT_EQ(error_of(crash.back())->code, 1001);
  s.run("ClearAllErrors()");
  at = point_of(s.run("Get(X(),Y(),Z())"));
  ASSERT_TRUE(at);
  EXPECT_NEAR(at->centre.x, 150 - test::k_sphere_radius_mm - test::k_stylus_radius_mm, 0.01);
  // A zero IJK and bad arguments.
  EXPECT_EQ(error_of(s.run("PtMeas(X(0),Y(0),Z(0),IJK(0,0,0))").back())->code, 1010);
  s.run("ClearAllErrors()");
  EXPECT_EQ(error_of(s.run("PtMeas(X(0),Y(0))").back())->code, 502);
}

TEST(IppdmeEmulator, ToolsAndPropertiesWithLimits) {
  test::IppdmeEmulatorThread server(options());
  Session s(server.port());
  s.start();
  auto tools = s.run("EnumTools()");
  ASSERT_EQ(tools.size(), 4u);
  EXPECT_EQ(tools[1], "00004 # \"TouchProbe\"");
  EXPECT_EQ(tools[2], "00004 # \"ScanProbe\"");
  EXPECT_EQ(error_of(s.run("FindTool(\"Laser\")").back())->code, 1502);
  s.run("ClearAllErrors()");
  auto set = s.run("SetProp(Tool.PtMeasPar.Speed(100))");
  ASSERT_EQ(set.size(), 3u);
  EXPECT_EQ(error_of(set[1])->code, 504);  // clamped, a warning ...
  EXPECT_EQ(error_of(set[1])->severity, 1);
  EXPECT_EQ(set.back(), Session::tag_of(s.last()) + " %") << set.back();  // ... and the command goes on
  EXPECT_EQ(s.data("GetProp(Tool.PtMeasPar.Speed())"), "# Tool.PtMeasPar.Speed(25)");
  EXPECT_EQ(s.data("GetProp(Tool.PtMeasPar.Speed.Max())"), "# Tool.PtMeasPar.Speed.Max(25)");
  EXPECT_EQ(error_of(s.run("GetProp(Tool.PtMeasPar.Colour())").back())->code, 509);
  s.run("ClearAllErrors()");
  // A tool change puts Act back to Def and costs machine time.
  const double before = server.machine_time_s();
  ASSERT_TRUE(s.ok("ChangeTool(\"ScanProbe\")"));
  EXPECT_NEAR(server.machine_time_s() - before, sim::k_tool_change_s, 1e-9);
  EXPECT_EQ(s.data("GetProp(Tool.PtMeasPar.Speed())"), "# Tool.PtMeasPar.Speed(5)");
}

TEST(IppdmeEmulator, MachineTimeFollowsTheSpeedsAndTheAcceleration) {
  // At 20x, a 100 mm search at 5 mm/s takes 20 s of machine time, 1 s here.
  test::IppdmeEmulatorThread server(options(20));
  Session s(server.port());
  s.start();
  s.run("GoTo(X(20),Y(20),Z(30))");
  s.run("SetProp(Tool.PtMeasPar.Approach(0),Tool.PtMeasPar.Search(99))");  // with r = 1: 100 mm
  const double before = server.machine_time_s();
  const auto started = std::chrono::steady_clock::now();
  auto miss = s.run("PtMeas(X(21),Y(20),Z(30),IJK(-1,0,0))");
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
  ASSERT_EQ(error_of(miss.back())->code, 1006);
  // Trapezoidal profile: 100 mm at 5 mm/s with 500 mm/s^2 is 20 s plus v/a.
  const double expected = 100.0 / 5 + 5.0 / 500;
  EXPECT_NEAR(server.machine_time_s() - before, expected, 1e-6);
  EXPECT_GT(wall, expected / 20 * 0.95);
  EXPECT_LT(wall, expected / 20 + 1.0);
}

TEST(IppdmeEmulator, AbortEStopsTheMotionAndNeedsClearAllErrors) {
  test::IppdmeEmulatorThread server(options(20));
  Session s(server.port());
  s.start();
  s.run("GoTo(X(20),Y(20),Z(30))");
  s.run("SetProp(Tool.PtMeasPar.Approach(0),Tool.PtMeasPar.Search(99))");
  s.client().send("00099 PtMeas(X(21),Y(20),Z(30),IJK(-1,0,0))");
  ASSERT_EQ(s.client().read_until("00099 &").back(), "00099 &");
  std::this_thread::sleep_for(300ms);
  s.client().send("E0001 AbortE()");
  const auto lines = s.client().read_until("E0001 %");
  bool aborted = false;
  for (const auto& l : lines)
    if (l.starts_with("00099") && error_of(l) && error_of(l)->code == 6) aborted = true;
  EXPECT_TRUE(aborted);
  EXPECT_EQ(lines.back(), "E0001 %");
  EXPECT_EQ(error_of(s.run("Get(X(),Y(),Z())").back())->code, 514);
  s.run("ClearAllErrors()");
  auto at = point_of(s.run("Get(X(),Y(),Z())"));
  ASSERT_TRUE(at);
  EXPECT_GT(at->centre.x, 21);   // it had started
  EXPECT_LT(at->centre.x, 110);  // and stopped well before the end
}

/// The scan data of a transaction: every number of its '#' lines.
std::vector<double> scan_numbers(const std::vector<std::string>& lines, std::size_t& data_lines) {
  std::vector<double> all;
  data_lines = 0;
  for (const auto& l : lines) {
    auto r = ippdme::parse_response_line(l);
    if (!r || r->marker != ippdme::Marker::data) continue;
    ++data_lines;
    auto v = ippdme::parse_scan_numbers(r->data, 6);
    EXPECT_TRUE(v) << l;
    if (v) all.insert(all.end(), v->begin(), v->end());
  }
  return all;
}

TEST(IppdmeEmulator, ScansTheRealSectionInBothFormsAtTheScanningSpeed) {
  for (const std::string version : {"1.4.3", "1.4"}) {
    sim::IppdmeEmulatorOptions o = options(2000);
    o.version = version;
    test::IppdmeEmulatorThread server(o);
    Session s(server.port());
    s.start();
    ASSERT_TRUE(s.ok("OnScanReport(X(),Y(),Z(),IJK())"));
    // The touch probe cannot scan.
    const std::string form_143 = "ScanInPlaneEndIsSphere(175,150,30,1,0,0,0,0,1,175,155,30,0.5,175,150,30,4,1,1,0,0)";
    const std::string form_14 = "ScanInPlaneEndIsSphere(175,150,30,1,0,0,175,155,30,0.5,175,150,30,4,1,0,0)";
    const std::string& scan = version == "1.4" ? form_14 : form_143;
    const std::string& other = version == "1.4" ? form_143 : form_14;
    EXPECT_EQ(error_of(s.run(scan).back())->code, 508);
    s.run("ClearAllErrors()");
    ASSERT_TRUE(s.ok("ChangeTool(\"ScanProbe\")"));
    ASSERT_TRUE(s.ok("SetProp(Tool.ScanPar.Speed(20))"));
    EXPECT_EQ(error_of(s.run(other).back())->code, 502);  // the other version's form
    s.run("ClearAllErrors()");
    s.run("GoTo(X(190),Y(150),Z(100))");
    s.run("GoTo(Z(30))");
    const double before = server.machine_time_s();
    // From the equator's side at z = 30: S on the surface at x = 175 (the
    // section's radius there is sqrt(25^2 - 5^2) = 24.49), approached along +x.
    const auto lines = s.run(scan);
    ASSERT_EQ(lines.back(), Session::tag_of(s.last()) + " %") << lines.back();
    std::size_t data_lines = 0;
    const auto v = scan_numbers(lines, data_lines);
    const std::size_t points = v.size() / 6;
    const double radius = std::sqrt(26.0 * 26.0 - 5.0 * 5.0);  // of the ball centre's circle
    double worst = 0;
    for (std::size_t k = 0; k < points; ++k) {
      const Vec3 c{v[6 * k], v[6 * k + 1], v[6 * k + 2]};
      worst = std::max(worst, std::abs(distance(c, test::k_sphere_centre) - 26));
      EXPECT_NEAR(c.z, 30, 1e-6);
    }
    EXPECT_LT(worst, 2 * sim::k_primitive_tolerance_mm + 1e-6) << version;
    // Once around at 0.5 mm, several points a line.
    EXPECT_NEAR(static_cast<double>(points), 2 * M_PI * radius / 0.5, 4) << version;
    EXPECT_LT(data_lines, points / 4);
    // Machine time: the implicit touch plus about a lap at 20 mm/s.
    const double lap_s = 2 * M_PI * radius / 20;
    const double spent = server.machine_time_s() - before;
    EXPECT_GT(spent, lap_s);
    EXPECT_LT(spent, lap_s + 10);
    ::testing::Test::RecordProperty("scan_s_" + version, std::to_string(spent));
  }
}

TEST(IppdmeEmulator, AnInjectedErrorAbortsTheCommandItStrikes) {
  sim::IppdmeEmulatorOptions o = options();
  o.faults.alarm_at_command = 4;
  test::IppdmeEmulatorThread server(o);
  Session s(server.port());
  ASSERT_EQ(s.run("StartSession()").back(), "00001 %");
  s.run("Home()");
  s.run("IsHomed()");
  s.client().send("00004 GoTo(Z(150))");
  const auto lines = s.client().read_until("E0000");
  auto e = error_of(lines.back());
  ASSERT_TRUE(e) << lines.back();
  EXPECT_EQ(e->severity, 2);
  EXPECT_EQ(e->code, 6);
  EXPECT_NE(e->text.find("alarm-at"), std::string::npos);
}

}  // namespace
}  // namespace lamina
