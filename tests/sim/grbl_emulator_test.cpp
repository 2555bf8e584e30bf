// The GRBL emulator answered over a real pty by a plain terminal-like client
// (raw reads and writes, no Lamina driver), checking GRBL 1.1's replies.
#include "sim/grbl_emulator.hpp"

#include <fcntl.h>
#include <poll.h>
#include <termios.h>
#include <unistd.h>

#include <array>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <future>
#include <regex>
#include <thread>

#include <gtest/gtest.h>
#include <spdlog/sinks/null_sink.h>
#include <spdlog/spdlog.h>

#include "sim/part.hpp"

namespace lamina::sim {
namespace {

using namespace std::chrono_literals;

/// An emulator on its own thread serving a sphere of radius 25 at (150,150,0).
class Emulator {
public:
  explicit Emulator(const std::string& faults = "", double time_scale = 20) {
    static int counter = 0;
    link_ = (std::filesystem::temp_directory_path() /
             ("lamina-grbl-" + std::to_string(::getpid()) + "-" + std::to_string(counter++)))
                .string();
    PartOptions po;
    po.place = Vec3{150, 150, 0};
    MachineOptions mo;
    mo.require_homing = false;
    machine_ = std::make_unique<Machine>(Part::load("sphere:25", po), mo);
    options_.pty_link = link_;
    options_.faults = parse_fault_spec(faults);
    options_.time_scale = time_scale;
    options_.control = control;
    std::promise<void> ready;
    auto ready_future = ready.get_future();
    options_.on_ready = [&ready](const std::string&) { ready.set_value(); };
    thread_ = std::thread([this] {
      auto log = std::make_shared<spdlog::logger>("grbl-test", std::make_shared<spdlog::sinks::null_sink_mt>());
      result_ = run_grbl_emulator(*machine_, options_, log, stop_);
    });
    if (ready_future.wait_for(10s) != std::future_status::ready) ADD_FAILURE() << "emulator did not come up";
  }
  ~Emulator() {
    stop_ = true;
    thread_.join();
  }
  const std::string& link() const { return link_; }
  std::shared_ptr<EmulatorControl> control = std::make_shared<EmulatorControl>();

private:
  std::string link_;
  std::unique_ptr<Machine> machine_;
  GrblEmulatorOptions options_;
  std::atomic<bool> stop_{false};
  drivers::Result<void> result_;
  std::thread thread_;
};

/// What a serial terminal does: raw bytes in, lines out.
class Terminal {
public:
  explicit Terminal(const std::string& path) {
    fd_ = ::open(path.c_str(), O_RDWR | O_NOCTTY | O_NONBLOCK);
    if (fd_ >= 0) {
      termios t{};
      ::tcgetattr(fd_, &t);
      ::cfmakeraw(&t);
      ::tcsetattr(fd_, TCSANOW, &t);
      // What the emulator said before anyone listened (its power-on banner)
      // waits in the pty: a terminal opened later starts from a clean slate.
      while (line(100ms) != "<timeout>") {
      }
      buffer_.clear();
    }
  }
  ~Terminal() {
    if (fd_ >= 0) ::close(fd_);
  }
  bool ok() const { return fd_ >= 0; }
  void send(const std::string& bytes) {
    std::size_t at = 0;
    while (at < bytes.size()) {
      const auto n = ::write(fd_, bytes.data() + at, bytes.size() - at);
      if (n > 0) at += static_cast<std::size_t>(n);
      else ::usleep(1000);
    }
  }
  /// The next line (CR LF stripped), or "<timeout>".
  std::string line(std::chrono::milliseconds timeout = 3000ms) {
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    for (;;) {
      const auto nl = buffer_.find('\n');
      if (nl != std::string::npos) {
        std::string l = buffer_.substr(0, nl);
        buffer_.erase(0, nl + 1);
        if (!l.empty() && l.back() == '\r') l.pop_back();
        return l;
      }
      const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now());
      if (left.count() <= 0) return "<timeout>";
      pollfd p{fd_, POLLIN, 0};
      if (::poll(&p, 1, static_cast<int>(left.count())) > 0) {
        char b[512];
        const auto n = ::read(fd_, b, sizeof b);
        if (n > 0) buffer_.append(b, static_cast<std::size_t>(n));
        else if (n == 0 || (errno != EAGAIN && errno != EINTR)) return "<hangup>";
      }
    }
  }
  /// Lines up to and including the first one matching `last`.
  std::vector<std::string> until(const std::string& last, std::chrono::milliseconds timeout = 5000ms) {
    std::vector<std::string> lines;
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    while (std::chrono::steady_clock::now() < deadline) {
      auto l = line(std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now()));
      if (l == "<timeout>" || l == "<hangup>") break;
      lines.push_back(l);
      if (l == last) return lines;
    }
    lines.push_back("<no " + last + ">");
    return lines;
  }
  /// Skip to the banner after a reset.
  void reset() {
    send("\x18");
    until("Grbl 1.1h ['$' for help]");
  }
  std::string command(const std::string& text) {
    send(text + "\n");
    return line();
  }

private:
  int fd_ = -1;
  std::string buffer_;
};

/// [PRB:x,y,z:f] -> x, y, z, f (NaN when the line is something else).
std::array<double, 4> prb(const std::string& line) {
  std::smatch m;
  if (!std::regex_match(line, m, std::regex(R"(\[PRB:(-?[0-9.]+),(-?[0-9.]+),(-?[0-9.]+):([01])\])")))
    return {NAN, NAN, NAN, NAN};
  return {std::stod(m[1]), std::stod(m[2]), std::stod(m[3]), std::stod(m[4])};
}

void expect_touch(const std::string& line, double x, double y, double z) {
  const auto p = prb(line);
  EXPECT_EQ(p[3], 1) << line;
  // The sphere is a tessellation within 2 um of the true surface; GRBL prints 3 decimals.
  EXPECT_NEAR(p[0], x, 0.0031) << line;
  EXPECT_NEAR(p[1], y, 0.0031) << line;
  EXPECT_NEAR(p[2], z, 0.0031) << line;
}

TEST(GrblEmulator, StartsLockedLikeGrblWithHomingEnabled) {
  Emulator emulator;
  Terminal t(emulator.link());
  ASSERT_TRUE(t.ok());
  t.send("\x18");
  EXPECT_EQ(t.line(), "");
  EXPECT_EQ(t.line(), "Grbl 1.1h ['$' for help]");
  EXPECT_EQ(t.line(), "[MSG:'$H'|'$X' to unlock]");
  EXPECT_EQ(t.command("G0 X10"), "error:9");
  t.send("?");
  EXPECT_EQ(t.line(), "<Alarm|MPos:0.000,0.000,200.000|FS:0,0>");
  EXPECT_EQ(t.command("$X"), "[MSG:Caution: Unlocked]");
  EXPECT_EQ(t.line(), "ok");
  t.send("?");
  EXPECT_EQ(t.line(), "<Idle|MPos:0.000,0.000,200.000|FS:0,0>");
}

TEST(GrblEmulator, HomesMovesAndProbesTheSphere) {
  Emulator emulator;
  Terminal t(emulator.link());
  t.reset();
  t.line();  // unlock message
  EXPECT_EQ(t.command("$H"), "ok");
  EXPECT_EQ(t.command("G21 G90"), "ok");
  EXPECT_EQ(t.command("G0 X150 Y150 Z100"), "ok");
  // G38.3 waits for the move, then probes down onto the top of the sphere:
  // ball centre at z = 50 + stylus radius 1.
  expect_touch(t.command("G38.3 Z20 F600"), 150, 150, 51);
  EXPECT_EQ(t.line(), "ok");
  // Sideways toward the equator from +x: centre at x = 150 + 25 + 1.
  EXPECT_EQ(t.command("G0 Z80"), "ok");
  EXPECT_EQ(t.command("G0 X200"), "ok");
  EXPECT_EQ(t.command("G0 Z25"), "ok");
  expect_touch(t.command("G38.3 X150 F600"), 176, 150, 25);
  EXPECT_EQ(t.line(), "ok");
  // A G38.3 miss is no alarm; a G38.2 miss is ALARM:5.
  EXPECT_EQ(t.command("G38.3 X220 F3000"), "[PRB:220.000,150.000,25.000:0]");
  EXPECT_EQ(t.line(), "ok");
  EXPECT_EQ(t.command("G38.2 X240 F3000"), "ALARM:5");
  EXPECT_EQ(t.line(), "[PRB:240.000,150.000,25.000:0]");
  EXPECT_EQ(t.line(), "ok");
  EXPECT_EQ(t.command("G0 X200"), "error:9");
}

TEST(GrblEmulator, AnswersErrorsWithGrblsNumbers) {
  Emulator emulator;
  Terminal t(emulator.link());
  t.reset();
  t.line();
  EXPECT_EQ(t.command("$X"), "[MSG:Caution: Unlocked]");
  t.line();
  EXPECT_EQ(t.command("G1 X10"), "error:22");        // no feed rate yet
  EXPECT_EQ(t.command("X"), "error:2");              // a letter without a value
  EXPECT_EQ(t.command("5"), "error:1");              // no letter
  EXPECT_EQ(t.command("G2 X10 Y10 R5"), "error:20"); // arcs are not emulated
  EXPECT_EQ(t.command("G0 G1 X1"), "error:21");      // two motions
  EXPECT_EQ(t.command("G0 X1 X2"), "error:25");      // repeated word
  EXPECT_EQ(t.command("G38.3 F100"), "error:26");    // probe without axis words
  EXPECT_EQ(t.command("$Q"), "error:3");
  EXPECT_EQ(t.command("$22=0"), "ok");
  EXPECT_EQ(t.command("$H"), "error:5");             // homing disabled
  EXPECT_EQ(t.command("$20=1"), "error:10");         // soft limits need homing
  EXPECT_EQ(t.command("G0 X" + std::string(90, '1')), "error:11");
  EXPECT_EQ(t.command(""), "ok");
}

TEST(GrblEmulator, ListsSettingsWithSoftLimitsAndTravel) {
  Emulator emulator;
  Terminal t(emulator.link());
  t.reset();
  t.line();
  t.send("$$\n");
  const auto lines = t.until("ok");
  auto has = [&](const std::string& s) { return std::find(lines.begin(), lines.end(), s) != lines.end(); };
  EXPECT_TRUE(has("$0=10"));
  EXPECT_TRUE(has("$20=1"));
  EXPECT_TRUE(has("$22=1"));
  EXPECT_TRUE(has("$130=300.000"));
  EXPECT_TRUE(has("$131=300.000"));
  EXPECT_TRUE(has("$132=200.000"));
  EXPECT_EQ(lines.back(), "ok");
}

TEST(GrblEmulator, SoftLimitIsACriticalAlarmUntilReset) {
  Emulator emulator;
  Terminal t(emulator.link());
  t.reset();
  t.line();
  t.command("$X");
  t.line();
  EXPECT_EQ(t.command("G0 X400"), "ALARM:2");
  EXPECT_EQ(t.line(), "[MSG:Reset to continue]");
  t.send("G0 X10\n");
  EXPECT_EQ(t.line(300ms), "<timeout>");  // nothing is served but '?' and ^X
  t.send("?");
  EXPECT_EQ(t.line(), "<Alarm|MPos:0.000,0.000,200.000|FS:0,0>");
  t.send("\x18");
  EXPECT_EQ(t.line(), "");
  EXPECT_EQ(t.line(), "Grbl 1.1h ['$' for help]");
  EXPECT_EQ(t.line(), "[MSG:'$H'|'$X' to unlock]");
}

TEST(GrblEmulator, FeedHoldResumeAndResetInMotion) {
  Emulator emulator("", 1.0);  // real time: the hold must land mid-move
  Terminal t(emulator.link());
  t.reset();
  t.line();
  t.command("$X");
  t.line();
  EXPECT_EQ(t.command("G1 X100 F3000"), "ok");  // 2 s of motion
  std::this_thread::sleep_for(300ms);
  t.send("!");
  std::this_thread::sleep_for(50ms);
  t.send("?");
  const auto held = t.line();
  EXPECT_TRUE(std::regex_match(held, std::regex(R"(<Hold:0\|MPos:([0-9.]+),0\.000,200\.000\|FS:\d+,0>)"))) << held;
  std::this_thread::sleep_for(200ms);
  t.send("?");
  EXPECT_EQ(t.line(), held);  // held still
  t.send("~");
  std::this_thread::sleep_for(100ms);
  t.send("?");
  EXPECT_EQ(t.line().substr(0, 5), "<Run|");
  t.send("\x18");  // reset while moving loses position: ALARM:3
  EXPECT_EQ(t.line(), "ALARM:3");
  EXPECT_EQ(t.line(), "");
  EXPECT_EQ(t.line(), "Grbl 1.1h ['$' for help]");
  EXPECT_EQ(t.line(), "[MSG:'$H'|'$X' to unlock]");
}

TEST(GrblEmulator, BytesBeyondTheReceiveBufferAreLost) {
  Emulator emulator;
  Terminal t(emulator.link());
  t.reset();
  t.line();
  t.command("$X");
  t.line();
  // A dwell holds the parser; 20 lines of 20 bytes overflow the 128-byte buffer.
  t.send("G4 P0.5\n");
  std::string flood;
  for (int i = 0; i < 20; ++i) flood += "G0 X10.000 Y10.000\n";
  std::this_thread::sleep_for(50ms);
  t.send(flood);
  int oks = 0;
  for (std::string l = t.line(); l != "<timeout>"; l = t.line(1000ms)) oks += l == "ok";
  EXPECT_GT(emulator.control->rx_overflow_bytes.load(), 0u);
  EXPECT_LT(oks, 21);  // the dwell's ok plus fewer than the 20 moves' oks
  EXPECT_GE(oks, 1 + 6);  // at least what fitted in 128 bytes
}

TEST(GrblEmulator, AlarmAtCommandNAndDisconnectAfterCommands) {
  {
    Emulator emulator("alarm-at=2");
    Terminal t(emulator.link());
    t.reset();
    t.line();
    EXPECT_EQ(t.command("$X"), "[MSG:Caution: Unlocked]");
    t.line();
    EXPECT_EQ(t.command("G0 X10"), "ALARM:1");
    EXPECT_EQ(t.line(), "[MSG:Reset to continue]");
  }
  {
    Emulator emulator("disconnect-commands=2,reconnect-after=1");  // 1 machine s = 50 ms
    auto t = std::make_unique<Terminal>(emulator.link());
    t->reset();
    t->line();
    EXPECT_EQ(t->command("$X"), "[MSG:Caution: Unlocked]");
    t->line();
    t->send("G0 X10\n");
    EXPECT_EQ(t->line(), "<hangup>");
    t.reset();
    bool back = false;
    for (int i = 0; i < 100 && !back; ++i) {
      std::this_thread::sleep_for(20ms);
      back = std::filesystem::exists(emulator.link());
    }
    ASSERT_TRUE(back) << "the link did not come back";
    Terminal again(emulator.link());
    ASSERT_TRUE(again.ok());
    again.reset();
    EXPECT_EQ(again.line(), "[MSG:'$H'|'$X' to unlock]");  // a power cycle
    EXPECT_EQ(emulator.control->disconnects.load(), 1u);
  }
}

}  // namespace
}  // namespace lamina::sim
