// The arm emulator: its sections of a sphere, and its stream read raw over a
// real pty, line by line.
#include "sim/arm_emulator.hpp"

#include <fcntl.h>
#include <poll.h>
#include <termios.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <future>
#include <thread>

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

TEST(ArmEmulator, TheOperatorTracesEachLevelWithTheBallOnTheSurface) {
  auto machine = sphere_machine();
  const std::string link = std::filesystem::temp_directory_path() / ("lamina-arm-" + std::to_string(::getpid()));
  ArmEmulatorOptions o;
  o.pty_link = link;
  o.from_z_mm = 10;
  o.to_z_mm = 40;
  o.step_z_mm = 15;  // levels 10, 25, 40
  o.time_scale = 20;
  o.hand_speed_mm_per_s = 100;  // 1 mm per sample: presses every other sample
  std::promise<void> ready;
  o.on_ready = [&](const std::string&) { ready.set_value(); };
  std::atomic<bool> stop{false};
  std::thread thread([&] {
    auto log = std::make_shared<spdlog::logger>("arm", std::make_shared<spdlog::sinks::null_sink_mt>());
    (void)run_arm_emulator(*machine, o, log, stop);
  });
  ASSERT_EQ(ready.get_future().wait_for(10s), std::future_status::ready);

  const int fd = ::open(link.c_str(), O_RDWR | O_NOCTTY);
  ASSERT_GE(fd, 0);
  termios t{};
  ::tcgetattr(fd, &t);
  ::cfmakeraw(&t);
  ::tcsetattr(fd, TCSANOW, &t);
  ASSERT_EQ(::write(fd, "\r\n", 2), 2);

  drivers::arm::StreamParser parser;
  int levels_ended = 0, take_points = 0, messages = 0, bad = 0;
  double last_t = -1;
  bool done = false;
  const auto deadline = std::chrono::steady_clock::now() + 30s;
  while (!done && std::chrono::steady_clock::now() < deadline) {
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
      if (r.status == drivers::arm::ParseStatus::bad) ++bad;
      if (r.status != drivers::arm::ParseStatus::complete) continue;
      if (line.kind == drivers::arm::LineKind::message) {
        ++messages;
        if (line.text == "trace done") done = true;
        continue;
      }
      const auto& s = line.sample;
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
  }
  ::close(fd);
  stop = true;
  thread.join();
  EXPECT_TRUE(done);
  EXPECT_EQ(bad, 0);
  EXPECT_EQ(levels_ended, 3);
  EXPECT_GE(messages, 1 + 3 + 1);  // ready, one per level, done
  // Circumferences at the ball's height: 2 pi sqrt(26^2 - dz^2) for dz 15, 0, 15, every 2 mm.
  const double expected = (2 * 2 * M_PI * std::sqrt(26.0 * 26 - 15 * 15) + 2 * M_PI * 26) / 2.0;
  EXPECT_NEAR(take_points, expected, 8);
}

}  // namespace
}  // namespace lamina::sim
