// The arm emulator: its sections of a sphere, and its stream read raw over a
// real pty, line by line.
#include "sim/arm_emulator.hpp"

#include <fcntl.h>
#include <poll.h>
#include <termios.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <future>
#include <thread>
#include <vector>

#include <gtest/gtest.h>
#include <spdlog/sinks/null_sink.h>

#include "drivers/arm_parser.hpp"
#include "sim/part.hpp"

namespace lamina::sim {
namespace {

using namespace std::chrono_literals;

std::unique_ptr<Machine> sphere_machine() {
  PartOptions po;
  po.place = Vec3{150, 150, 0};
  MachineOptions mo;
  mo.require_homing = false;
  return std::make_unique<Machine>(Part::load("sphere:25", po), mo);
}

TEST(ArmEmulator, SectionsOfASphereAreCirclesOfTheRightRadius) {
  auto machine = sphere_machine();
  for (double z : {1.0, 10.0, 25.0, 49.0}) {
    const auto contours = section_contours(*machine, z);
    ASSERT_EQ(contours.size(), 1u) << "z=" << z;
    const double expected = std::sqrt(25.0 * 25.0 - (z - 25) * (z - 25));
    for (const auto& p : contours[0]) {
      EXPECT_NEAR(std::hypot(p.x - 150, p.y - 150), expected, 0.005) << "z=" << z;
      EXPECT_DOUBLE_EQ(p.z, z);
    }
    EXPECT_GT(contours[0].size(), 16u);
  }
  EXPECT_TRUE(section_contours(*machine, 60).empty());
}

/// What a reader of the arm's stream got, up to "# trace done".
struct Trace {
  std::vector<drivers::ArmSample> samples;
  int messages = 0, bad = 0;
  bool done = false;
};

/// Runs the arm emulator with `o` on a real pty and reads its stream raw.
Trace read_trace(Machine& machine, ArmEmulatorOptions o) {
  const std::string link = std::filesystem::temp_directory_path() / ("lamina-arm-" + std::to_string(::getpid()));
  o.pty_link = link;
  std::promise<void> ready;
  o.on_ready = [&](const std::string&) { ready.set_value(); };
  std::atomic<bool> stop{false};
  std::thread thread([&] {
    auto log = std::make_shared<spdlog::logger>("arm", std::make_shared<spdlog::sinks::null_sink_mt>());
    (void)run_arm_emulator(machine, o, log, stop);
  });
  Trace trace;
  if (ready.get_future().wait_for(10s) != std::future_status::ready) {
    ADD_FAILURE() << "the arm emulator never came up";
    stop = true;
    thread.join();
    return trace;
  }
  const int fd = ::open(link.c_str(), O_RDWR | O_NOCTTY);
  EXPECT_GE(fd, 0);
  termios t{};
  ::tcgetattr(fd, &t);
  ::cfmakeraw(&t);
  ::tcsetattr(fd, TCSANOW, &t);
  EXPECT_EQ(::write(fd, "\r\n", 2), 2);

  drivers::arm::StreamParser parser;
  const auto deadline = std::chrono::steady_clock::now() + 30s;
  while (fd >= 0 && !trace.done && std::chrono::steady_clock::now() < deadline) {
    pollfd p{fd, POLLIN, 0};
    if (::poll(&p, 1, 200) <= 0) continue;
    char buffer[1024];
    const auto n = ::read(fd, buffer, sizeof buffer);
    if (n <= 0) break;
    const char* at = buffer;
    const char* end = buffer + n;
    while (at != end) {
      drivers::arm::Line line;
      const auto r = parser.parse(at, end, line);
      at += r.consumed;
      if (r.status == drivers::arm::ParseStatus::bad) ++trace.bad;
      if (r.status != drivers::arm::ParseStatus::complete) continue;
      if (line.kind == drivers::arm::LineKind::message) {
        ++trace.messages;
        if (line.text == "trace done") trace.done = true;
        continue;
      }
      trace.samples.push_back(line.sample);
    }
  }
  if (fd >= 0) ::close(fd);
  stop = true;
  thread.join();
  return trace;
}

TEST(ArmEmulator, TheOperatorTracesEachLevelWithTheBallOnTheSurface) {
  auto machine = sphere_machine();
  ArmEmulatorOptions o;
  o.from_z_mm = 10;
  o.to_z_mm = 40;
  o.step_z_mm = 15;  // levels 10, 25, 40
  o.time_scale = 20;
  o.hand_speed_mm_per_s = 100;  // 1 mm per sample: presses every other sample
  const Trace trace = read_trace(*machine, o);
  int levels_ended = 0, take_points = 0;
  double last_t = -1;
  for (const auto& s : trace.samples) {
    EXPECT_GT(s.t_ms, last_t);
    last_t = s.t_ms;
    if (s.buttons & drivers::arm::k_button_take_point) {
      ++take_points;
      // The ball centre is held at the stylus radius (1 mm) from the surface:
      // 26 mm from the sphere's centre, give or take the hand's jitter.
      const double r = std::hypot(s.position.x - 150, s.position.y - 150, s.position.z - 25);
      EXPECT_NEAR(r, 26, 0.1) << "t=" << s.t_ms;
    }
    if (s.buttons & drivers::arm::k_button_end_of_level) ++levels_ended;
  }
  EXPECT_TRUE(trace.done);
  EXPECT_EQ(trace.bad, 0);
  EXPECT_EQ(levels_ended, 3);
  EXPECT_GE(trace.messages, 1 + 3 + 1);  // ready, one per level, done
  // Circumferences at the ball's height: 2 pi sqrt(26^2 - dz^2) for dz 15, 0, 15, every 2 mm.
  const double expected = (2 * 2 * M_PI * std::sqrt(26.0 * 26 - 15 * 15) + 2 * M_PI * 26) / 2.0;
  EXPECT_NEAR(take_points, expected, 8);
  // The operator's time is the machine time: the ball's path (2 mm per
  // take-point) at the hand's 100 mm/s.
  EXPECT_NEAR(machine->machine_time_s(), 2 * expected / o.hand_speed_mm_per_s, 0.1);
}

TEST(ArmEmulator, WithoutJitterEveryTracedBallTouchesThePartExactly) {
  // Levels near the poles too, where the surface is far from upright: the
  // ball sits well outside the section point and a fixed-step search for it
  // falls short.
  auto machine = sphere_machine();
  ArmEmulatorOptions o;
  o.from_z_mm = 0.5;
  o.to_z_mm = 49.5;
  o.step_z_mm = 7;  // 0.5, 7.5, ..., 49.5
  o.time_scale = 20;
  o.hand_speed_mm_per_s = 200;
  o.jitter_mm = 0;
  const Trace trace = read_trace(*machine, o);
  EXPECT_TRUE(trace.done);
  EXPECT_EQ(trace.bad, 0);
  const Part& part = *machine->part();
  double worst = 0;
  int traced = 0;
  for (const auto& s : trace.samples) {
    if (s.buttons == 0) continue;  // at rest, away from the part
    ++traced;
    // Each path vertex is a ball centre at the stylus radius from the mesh
    // (to 1e-7 mm); a sample between two vertices lies on their chord, up
    // to its sagitta (about 1.5 um here) inside, and the stream prints 4
    // decimals. A ball that falls short of the surface misses by 0.1 mm.
    const double error = std::abs(part.distance(s.position) - 1.0);
    worst = std::max(worst, error);
    EXPECT_LT(error, 0.003) << "z=" << s.position.z;
  }
  EXPECT_GT(traced, 100);
  ::testing::Test::RecordProperty("worst_ball_distance_error_um", std::to_string(worst * 1000));
}

TEST(ArmEmulator, TheOperatorSlidesOverGapsTooNarrowForTheBallWithoutCrossingItsPath) {
  // CGAL's handle at 100 mm: between z = 35.7 and 43.7 its section has a
  // crack narrower than the 2 mm ball and a notch under an overhang. The
  // distance is unsigned, so a search along a crack wall's normal found the
  // radius again behind the opposite wall, inside the material; and one ball
  // centre per section point, in section order, went back and forth in the
  // notch. Either made the path cross itself (laminad refused 5 levels). The
  // operator now follows the curve at the radius, over the mouths.
  const auto raw = Part::load(std::string(LAMINA_CGAL_MESHES) + "/handle.off");
  const Box3 box = raw->bounding_box();
  PartOptions po;
  po.scale = 100 / std::max({box.max.x - box.min.x, box.max.y - box.min.y, box.max.z - box.min.z});
  po.place = Vec3{150, 150, 0};
  MachineOptions mo;
  mo.require_homing = false;
  Machine machine(Part::load(std::string(LAMINA_CGAL_MESHES) + "/handle.off", po), mo);
  ArmEmulatorOptions o;
  o.from_z_mm = 37.6744;
  o.to_z_mm = 43.6744;
  o.step_z_mm = 2;
  o.time_scale = 20;
  o.hand_speed_mm_per_s = 200;
  o.jitter_mm = 0;
  const Trace trace = read_trace(machine, o);
  EXPECT_TRUE(trace.done);
  const Part& part = *machine.part();
  int traced = 0, inside = 0;
  std::vector<std::vector<Vec3>> levels(1);
  for (const auto& s : trace.samples) {
    if (s.buttons & drivers::arm::k_button_take_point) {
      ++traced;
      if (part.inside(s.position)) ++inside;
      levels.back().push_back(s.position);
    }
    if (s.buttons & drivers::arm::k_button_end_of_level) levels.emplace_back();
  }
  EXPECT_GT(traced, 300);  // four levels of about 200 mm, a press every 2 mm
  EXPECT_EQ(inside, 0) << "of " << traced << " take-point presses";
  // The hand never doubles back across its own path: no two steps between
  // presses cross (a step longer than 6 mm is the move to the next contour).
  auto cross = [](const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& d) {
    auto side = [](const Vec3& p, const Vec3& q, const Vec3& r) { return (q.x - p.x) * (r.y - p.y) - (q.y - p.y) * (r.x - p.x); };
    return side(a, b, c) * side(a, b, d) < 0 && side(c, d, a) * side(c, d, b) < 0;
  };
  int crossings = 0;
  for (const auto& presses : levels)
    for (std::size_t a = 0; a + 1 < presses.size(); ++a) {
      if (std::hypot(presses[a + 1].x - presses[a].x, presses[a + 1].y - presses[a].y) > 6) continue;
      for (std::size_t b = a + 2; b + 1 < presses.size(); ++b)
        if (std::hypot(presses[b + 1].x - presses[b].x, presses[b + 1].y - presses[b].y) <= 6 &&
            cross(presses[a], presses[a + 1], presses[b], presses[b + 1]))
          ++crossings;
    }
  EXPECT_EQ(crossings, 0);
}

}  // namespace
}  // namespace lamina::sim
