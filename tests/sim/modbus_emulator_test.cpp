// The Modbus emulator seen from a plain libmodbus client (not Lamina's
// driver): the register map of DESIGN.md section 4.5 word by word, motion in
// machine time, and each fault as a client observes it.

#include <modbus/modbus.h>

#include <gtest/gtest.h>

#include <array>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <thread>
#include <vector>
#include <unistd.h>

#include "tests/sim/modbus_emulator_fixture.hpp"

namespace lamina {
namespace {

using Clock = std::chrono::steady_clock;
using namespace std::chrono_literals;

// Status bits of section 4.5.
constexpr std::uint16_t k_ready = 1u << 0, k_moving = 1u << 1, k_in_position = 1u << 2, k_touched = 1u << 3,
                        k_alarm = 1u << 4, k_homed = 1u << 5, k_missed = 1u << 6;

std::int32_t counts(const std::uint16_t* r) {
  return static_cast<std::int32_t>((static_cast<std::uint32_t>(r[0]) << 16) | r[1]);  // high word first
}

struct Client {
  explicit Client(modbus_t* c) : ctx(c) {}
  ~Client() {
    if (ctx) {
      modbus_close(ctx);
      modbus_free(ctx);
    }
  }
  modbus_t* ctx;

  bool connect() {
    modbus_set_response_timeout(ctx, 0, 300000);
    return modbus_connect(ctx) == 0;
  }
  std::array<std::uint16_t, 15> inputs() {
    std::array<std::uint16_t, 15> r{};
    EXPECT_EQ(modbus_read_input_registers(ctx, 0, 15, r.data()), 15) << modbus_strerror(errno);
    return r;
  }
  void write_target_um(std::int32_t x, std::int32_t y, std::int32_t z, std::uint16_t feed, std::uint16_t mode) {
    const std::uint16_t regs[8] = {
        static_cast<std::uint16_t>(static_cast<std::uint32_t>(x) >> 16), static_cast<std::uint16_t>(x & 0xFFFF),
        static_cast<std::uint16_t>(static_cast<std::uint32_t>(y) >> 16), static_cast<std::uint16_t>(y & 0xFFFF),
        static_cast<std::uint16_t>(static_cast<std::uint32_t>(z) >> 16), static_cast<std::uint16_t>(z & 0xFFFF),
        feed, mode};
    ASSERT_EQ(modbus_write_registers(ctx, 0, 8, regs), 8) << modbus_strerror(errno);
  }
  void command(std::uint16_t c) { ASSERT_EQ(modbus_write_register(ctx, 8, c), 1) << modbus_strerror(errno); }
  /// Poll until the sequence number leaves `from`; the inputs then.
  std::array<std::uint16_t, 15> wait_sequence_change(std::uint16_t from, std::chrono::milliseconds limit = 5000ms) {
    const auto until = Clock::now() + limit;
    for (;;) {
      auto r = inputs();
      if (r[2] != from || Clock::now() > until) return r;
      std::this_thread::sleep_for(1ms);
    }
  }
  /// Write a target, go, and wait for the move to end.
  std::array<std::uint16_t, 15> go(std::int32_t x, std::int32_t y, std::int32_t z, std::uint16_t feed, std::uint16_t mode) {
    const auto seq = inputs()[2];
    write_target_um(x, y, z, feed, mode);
    command(1);
    return wait_sequence_change(seq);
  }
  void home() {
    const auto seq = inputs()[2];
    command(3);
    auto r = wait_sequence_change(seq);
    ASSERT_TRUE(r[0] & k_homed);
  }
};

sim::ModbusEmulatorOptions tcp_options(double time_scale = 50) {
  sim::ModbusEmulatorOptions o;
  o.transport = sim::ModbusTransport::tcp;
  o.port = 0;
  o.time_scale = time_scale;
  return o;
}

TEST(ModbusEmulator, ServesTheDocumentedRegisterMapOverTcp) {
  test::EmulatorThread emu(tcp_options());
  ASSERT_TRUE(emu.up()) << emu.error().value_or("not listening");
  Client c(modbus_new_tcp("127.0.0.1", emu.port()));
  ASSERT_TRUE(c.connect());

  auto r = c.inputs();
  EXPECT_FALSE(r[0] & k_homed);
  EXPECT_TRUE(r[0] & k_ready);
  const std::uint16_t seq0 = r[2];

  // Command register: zeroed when taken.
  c.command(3);
  std::uint16_t command = 99;
  ASSERT_EQ(modbus_read_registers(c.ctx, 8, 1, &command), 1);
  EXPECT_EQ(command, 0);
  r = c.wait_sequence_change(seq0);
  EXPECT_EQ(static_cast<std::uint16_t>(seq0 + 1), r[2]);
  EXPECT_TRUE(r[0] & k_homed);
  EXPECT_TRUE(r[0] & k_in_position);
  EXPECT_NEAR(counts(&r[3]) / 1000.0, 0.0, 1e-3);
  EXPECT_NEAR(counts(&r[7]) / 1000.0, 200.0, 1e-3);

  // A move to a negative X: signed 32-bit, high word first, um.
  c.write_target_um(-12345, 250000, 180000, 6000, 0);
  c.command(1);
  r = c.wait_sequence_change(r[2]);
  EXPECT_EQ(static_cast<std::uint16_t>(seq0 + 2), r[2]);
  EXPECT_TRUE(r[0] & k_in_position);
  EXPECT_EQ(r[3], 0xFFFF);  // high word of a small negative count
  EXPECT_EQ(counts(&r[3]), -12345);
  EXPECT_EQ(counts(&r[5]), 250000);
  EXPECT_EQ(counts(&r[7]), 180000);
}

TEST(ModbusEmulator, ProbeLatchesTheTouchOrReportsAMiss) {
  test::EmulatorThread emu(tcp_options());
  ASSERT_TRUE(emu.up());
  Client c(modbus_new_tcp("127.0.0.1", emu.port()));
  ASSERT_TRUE(c.connect());
  c.home();
  auto r = c.go(150000, 150000, 100000, 6000, 0);
  ASSERT_TRUE(r[0] & k_in_position);

  // Straight down onto the top of the sphere: ball centre at z = 50 + 1.
  r = c.go(150000, 150000, 20000, 300, 1);
  ASSERT_TRUE(r[0] & k_touched) << "status " << r[0];
  EXPECT_FALSE(r[0] & k_missed);
  EXPECT_NEAR(counts(&r[9]) / 1000.0, 150.0, 0.003);
  EXPECT_NEAR(counts(&r[11]) / 1000.0, 150.0, 0.003);
  EXPECT_NEAR(counts(&r[13]) / 1000.0, 51.0, 0.003);
  const auto latched_z = counts(&r[13]);

  // A probe move in free air: missed, the latch keeps the last touch.
  r = c.go(150000, 150000, 100000, 3000, 0);
  r = c.go(250000, 150000, 100000, 3000, 1);
  EXPECT_TRUE(r[0] & k_missed);
  EXPECT_FALSE(r[0] & k_touched);
  EXPECT_EQ(counts(&r[3]), 250000);
  EXPECT_EQ(counts(&r[13]), latched_z);
}

TEST(ModbusEmulator, MotionTakesMachineTimeAndStopEndsIt) {
  test::EmulatorThread emu(tcp_options(10.0));
  ASSERT_TRUE(emu.up());
  Client c(modbus_new_tcp("127.0.0.1", emu.port()));
  ASSERT_TRUE(c.connect());
  c.home();
  // 60 mm at 60 mm/min: 60 s of machine time, 6 s real at time scale 10.
  auto seq = c.inputs()[2];
  c.write_target_um(60000, 0, 200000, 60, 0);
  c.command(1);
  std::this_thread::sleep_for(200ms);
  auto r = c.inputs();
  EXPECT_TRUE(r[0] & k_moving);
  EXPECT_FALSE(r[0] & k_ready);
  EXPECT_EQ(r[2], seq);
  const double x_mid = counts(&r[3]) / 1000.0;
  EXPECT_GT(x_mid, 0.0);
  EXPECT_LT(x_mid, 60.0);

  // A second go while moving: exception 6 (server busy).
  EXPECT_EQ(modbus_write_register(c.ctx, 8, 1), -1);
  EXPECT_EQ(errno, EMBXSBUSY);

  c.command(2);
  r = c.inputs();
  EXPECT_EQ(r[2], static_cast<std::uint16_t>(seq + 1));
  EXPECT_FALSE(r[0] & k_moving);
  EXPECT_FALSE(r[0] & k_in_position);
  EXPECT_TRUE(r[0] & k_ready);
  const double x_stop = counts(&r[3]) / 1000.0;
  EXPECT_LT(x_stop, 30.0);
  std::this_thread::sleep_for(100ms);
  EXPECT_EQ(counts(&c.inputs()[3]) / 1000.0, x_stop);  // it stays there
}

TEST(ModbusEmulator, AlarmsForBadTargetsUntilCleared) {
  test::EmulatorThread emu(tcp_options());
  ASSERT_TRUE(emu.up());
  Client c(modbus_new_tcp("127.0.0.1", emu.port()));
  ASSERT_TRUE(c.connect());

  // Go before home: alarm 3.
  c.write_target_um(10000, 10000, 100000, 3000, 0);
  c.command(1);
  auto r = c.inputs();
  EXPECT_TRUE(r[0] & k_alarm);
  EXPECT_FALSE(r[0] & k_ready);
  EXPECT_EQ(r[1], 3);
  c.command(4);
  r = c.inputs();
  EXPECT_FALSE(r[0] & k_alarm);
  EXPECT_EQ(r[1], 0);

  c.home();
  // Beyond the soft limits: alarm 1, no motion, sequence unchanged.
  const auto seq = c.inputs()[2];
  c.write_target_um(10000, 10000, 250000, 3000, 0);
  c.command(1);
  r = c.inputs();
  EXPECT_TRUE(r[0] & k_alarm);
  EXPECT_EQ(r[1], 1);
  EXPECT_EQ(r[2], seq);
  // Refused while in alarm.
  c.write_target_um(10000, 10000, 150000, 3000, 0);
  c.command(1);
  EXPECT_EQ(c.inputs()[2], seq);
  c.command(4);
  c.command(1);
  r = c.wait_sequence_change(seq);
  EXPECT_TRUE(r[0] & k_in_position);

  // Through the sphere: the ball would collide (alarm 2).
  c.write_target_um(150000, 150000, 20000, 3000, 0);
  c.command(1);
  r = c.inputs();
  // The move to (150,150,20) from above passes through the part.
  EXPECT_TRUE(r[0] & k_alarm);
  EXPECT_EQ(r[1], 2);
}

TEST(ModbusEmulator, ReadingOutsideTheMapIsAnIllegalAddress) {
  test::EmulatorThread emu(tcp_options());
  ASSERT_TRUE(emu.up());
  Client c(modbus_new_tcp("127.0.0.1", emu.port()));
  ASSERT_TRUE(c.connect());
  std::uint16_t regs[4];
  EXPECT_EQ(modbus_read_input_registers(c.ctx, 14, 2, regs), -1);
  EXPECT_EQ(errno, EMBXILADD);
  EXPECT_EQ(modbus_read_registers(c.ctx, 9, 1, regs), -1);
  EXPECT_EQ(errno, EMBXILADD);
}

TEST(ModbusEmulator, ExceptionFaultAnswersEveryNthRequestWithException4) {
  auto o = tcp_options();
  o.faults.modbus_exception_every = 3;
  test::EmulatorThread emu(o);
  ASSERT_TRUE(emu.up());
  Client c(modbus_new_tcp("127.0.0.1", emu.port()));
  ASSERT_TRUE(c.connect());
  std::uint16_t regs[15];
  int failures = 0;
  for (int i = 1; i <= 9; ++i) {
    const int rc = modbus_read_input_registers(c.ctx, 0, 15, regs);
    if (i % 3 == 0) {
      EXPECT_EQ(rc, -1) << "request " << i;
      EXPECT_EQ(errno, EMBXSFAIL);
      ++failures;
    } else {
      EXPECT_EQ(rc, 15) << "request " << i;
    }
  }
  EXPECT_EQ(failures, 3);
  EXPECT_EQ(emu.control().exceptions, 3u);
}

TEST(ModbusEmulator, SilenceFaultStopsAnsweringButKeepsTheLink) {
  auto o = tcp_options();
  o.faults.silence_after_requests = 2;
  test::EmulatorThread emu(o);
  ASSERT_TRUE(emu.up());
  Client c(modbus_new_tcp("127.0.0.1", emu.port()));
  ASSERT_TRUE(c.connect());
  modbus_set_response_timeout(c.ctx, 0, 100000);
  std::uint16_t regs[15];
  EXPECT_EQ(modbus_read_input_registers(c.ctx, 0, 15, regs), 15);
  EXPECT_EQ(modbus_read_input_registers(c.ctx, 0, 15, regs), 15);
  const auto t0 = Clock::now();
  EXPECT_EQ(modbus_read_input_registers(c.ctx, 0, 15, regs), -1);
  EXPECT_EQ(errno, ETIMEDOUT);
  EXPECT_GE(Clock::now() - t0, 90ms);
  EXPECT_TRUE(emu.up());
  emu.control().faults_enabled = false;
  EXPECT_EQ(modbus_read_input_registers(c.ctx, 0, 15, regs), 15) << modbus_strerror(errno);
}

TEST(ModbusEmulator, DelayFaultHoldsEveryReplyBack) {
  auto o = tcp_options();
  o.faults.delay_ms = 60;
  test::EmulatorThread emu(o);
  ASSERT_TRUE(emu.up());
  Client c(modbus_new_tcp("127.0.0.1", emu.port()));
  ASSERT_TRUE(c.connect());
  std::uint16_t regs[15];
  const auto t0 = Clock::now();
  EXPECT_EQ(modbus_read_input_registers(c.ctx, 0, 15, regs), 15);
  const auto took = Clock::now() - t0;
  EXPECT_GE(took, 55ms);
  EXPECT_LT(took, 290ms);
}

TEST(ModbusEmulator, DisconnectAfterCommandsDropsTheLinkAndReconnectBringsItBack) {
  auto o = tcp_options();
  o.faults.disconnect_after_commands = 1;
  o.faults.reconnect_after_s = 10;  // machine seconds: 0.2 s at time scale 50
  test::EmulatorThread emu(o);
  ASSERT_TRUE(emu.up());
  const int port = emu.port();
  Client c(modbus_new_tcp("127.0.0.1", port));
  ASSERT_TRUE(c.connect());
  c.command(3);
  std::uint16_t regs[15];
  std::this_thread::sleep_for(50ms);
  EXPECT_EQ(modbus_read_input_registers(c.ctx, 0, 15, regs), -1);
  EXPECT_EQ(emu.control().disconnects, 1u);
  {
    Client again(modbus_new_tcp("127.0.0.1", port));
    EXPECT_FALSE(again.connect());  // the listener is gone too
  }
  const auto until = Clock::now() + 5s;
  bool back = false;
  while (!back && Clock::now() < until) {
    Client again(modbus_new_tcp("127.0.0.1", port));
    back = again.connect() && modbus_read_input_registers(again.ctx, 0, 15, regs) == 15;
    if (!back) std::this_thread::sleep_for(20ms);
  }
  EXPECT_TRUE(back);
  EXPECT_EQ(emu.port(), port);
}

TEST(ModbusEmulator, ServesRtuOnAPtyLinkForItsUnitOnly) {
  const std::string link = "/tmp/lamina-modbus-emu-" + std::to_string(::getpid());
  sim::ModbusEmulatorOptions o;
  o.transport = sim::ModbusTransport::rtu;
  o.pty_link = link;
  o.unit = 7;
  o.time_scale = 50;
  test::EmulatorThread emu(o);
  ASSERT_TRUE(emu.up()) << emu.error().value_or("not up");

  Client c(modbus_new_rtu(link.c_str(), 115200, 'N', 8, 1));
  ASSERT_NE(c.ctx, nullptr);
  modbus_set_slave(c.ctx, 7);
  ASSERT_TRUE(c.connect()) << modbus_strerror(errno);
  c.home();
  auto r = c.go(150000, 150000, 100000, 6000, 0);
  EXPECT_EQ(counts(&r[7]), 100000);
  r = c.go(150000, 150000, 0, 300, 1);
  ASSERT_TRUE(r[0] & k_touched);
  EXPECT_NEAR(counts(&r[13]) / 1000.0, 51.0, 0.003);

  // Another unit id on the same line: no answer.
  modbus_set_slave(c.ctx, 8);
  modbus_set_response_timeout(c.ctx, 0, 100000);
  std::uint16_t regs[15];
  EXPECT_EQ(modbus_read_input_registers(c.ctx, 0, 15, regs), -1);
  EXPECT_EQ(errno, ETIMEDOUT);
}

// ----- drop= and corrupt= on the reply frames ------------------------------------

/// What a plain libmodbus client makes of `reads` reads of the 15 input
/// registers: 0 for a good reply (whose values must equal `clean`), else the
/// errno; after a failure the client flushes, as a Modbus master does.
std::vector<int> read_outcomes(Client& c, int reads, const std::array<std::uint16_t, 15>& clean) {
  std::vector<int> outcomes;
  for (int i = 0; i < reads; ++i) {
    std::array<std::uint16_t, 15> r{};
    if (modbus_read_input_registers(c.ctx, 0, 15, r.data()) == 15) {
      EXPECT_EQ(r, clean) << "read " << i << ": a reply taken as good carries damaged values";
      outcomes.push_back(0);
    } else {
      outcomes.push_back(errno);
      modbus_flush(c.ctx);
    }
  }
  return outcomes;
}

sim::ModbusEmulatorOptions rtu_options(const std::string& link, const char* faults, std::uint64_t seed) {
  sim::ModbusEmulatorOptions o;
  o.transport = sim::ModbusTransport::rtu;
  o.pty_link = link;
  o.time_scale = 50;
  o.faults = sim::parse_fault_spec(faults);
  o.seed = seed;
  return o;
}

/// The 15 input registers with faults off (the emulator idles: they do not change).
std::array<std::uint16_t, 15> clean_inputs(test::EmulatorThread& emu, Client& c) {
  emu.control().faults_enabled = false;
  auto clean = c.inputs();
  emu.control().faults_enabled = true;
  return clean;
}

/// Runs an RTU emulator with `faults` and `seed`, reads 120 times; the outcomes.
std::vector<int> rtu_outcomes(const char* faults, std::uint64_t seed, std::uint64_t* damaged) {
  const std::string link = "/tmp/lamina-modbus-faults-" + std::to_string(::getpid()) + "-" + std::to_string(seed);
  test::EmulatorThread emu(rtu_options(link, faults, seed));
  EXPECT_TRUE(emu.up()) << emu.error().value_or("not up");
  Client c(modbus_new_rtu(link.c_str(), 115200, 'N', 8, 1));
  modbus_set_slave(c.ctx, 1);
  EXPECT_TRUE(c.connect()) << modbus_strerror(errno);
  modbus_set_response_timeout(c.ctx, 1, 0);    // a loaded machine never times a good reply out
  modbus_set_byte_timeout(c.ctx, 0, 50000);    // a frame cut short: given up 50 ms after its last byte
  const auto clean = clean_inputs(emu, c);
  const auto before = emu.control().damaged_replies.load();
  auto outcomes = read_outcomes(c, 120, clean);
  *damaged = emu.control().damaged_replies - before;
  return outcomes;
}

TEST(ModbusEmulator, RtuCorruptedRepliesFailAtTheClientAndTheSeedFixesWhich) {
  std::uint64_t damaged = 0;
  const auto outcomes = rtu_outcomes("corrupt=0.01", 7, &damaged);
  int crc = 0, failed = 0;
  for (int e : outcomes) {
    if (e != 0) ++failed;
    if (e == EMBBADCRC) ++crc;
  }
  // A reply is 35 bytes: about 30 % of them carry a flipped bit.
  EXPECT_GT(damaged, 10u);
  // CRC-16 catches every single-bit flip: each damaged reply fails at the
  // client (a CRC error, or a wrong unit id, or a frame cut short), and no
  // clean one does.
  EXPECT_EQ(static_cast<std::uint64_t>(failed), damaged);
  EXPECT_GT(crc, 0);
  ::testing::Test::RecordProperty("damaged_replies", std::to_string(damaged));
  ::testing::Test::RecordProperty("crc_errors", std::to_string(crc));
  // Seeded: the same seed damages the same replies the same way; another does not.
  std::uint64_t again_damaged = 0, other_damaged = 0;
  EXPECT_EQ(rtu_outcomes("corrupt=0.01", 7, &again_damaged), outcomes);
  EXPECT_EQ(again_damaged, damaged);
  EXPECT_NE(rtu_outcomes("corrupt=0.01", 8, &other_damaged), outcomes);
}

TEST(ModbusEmulator, RtuDroppedBytesCutFramesShort) {
  std::uint64_t damaged = 0;
  const auto outcomes = rtu_outcomes("drop=0.01", 3, &damaged);
  int failed = 0;
  for (int e : outcomes) failed += e != 0;
  EXPECT_GT(damaged, 10u);
  EXPECT_EQ(static_cast<std::uint64_t>(failed), damaged);
  ::testing::Test::RecordProperty("damaged_replies", std::to_string(damaged));
}

TEST(ModbusEmulator, TcpDamagedRepliesAreMalformedOrShortNeverWrongValues) {
  auto o = tcp_options();
  o.faults = sim::parse_fault_spec("drop=0.004,corrupt=0.03");
  o.seed = 5;
  test::EmulatorThread emu(o);
  ASSERT_TRUE(emu.up());
  Client c(modbus_new_tcp("127.0.0.1", emu.port()));
  ASSERT_TRUE(c.connect());
  modbus_set_response_timeout(c.ctx, 1, 0);
  modbus_set_byte_timeout(c.ctx, 0, 50000);
  const auto clean = clean_inputs(emu, c);
  const auto outcomes = read_outcomes(c, 150, clean);  // values of good replies checked inside
  int failed = 0, timeouts = 0, malformed = 0;
  for (int e : outcomes) {
    failed += e != 0;
    timeouts += e == ETIMEDOUT;
    malformed += e != 0 && e != ETIMEDOUT;
  }
  const auto& control = emu.control();
  EXPECT_GT(control.dropped_bytes, 0u);
  EXPECT_GT(control.corrupted_bytes, 0u);
  EXPECT_GT(timeouts, 0) << "a dropped byte leaves the reply short";
  EXPECT_GT(malformed, 0) << "a flipped header bit makes the reply malformed";
  // A flip in a field libmodbus does not check (the MBAP length) passes
  // unnoticed, with the values intact: at most every damaged reply fails.
  EXPECT_LE(static_cast<std::uint64_t>(failed), control.damaged_replies.load());
  ::testing::Test::RecordProperty("damaged_replies", std::to_string(control.damaged_replies.load()));
  ::testing::Test::RecordProperty("timeouts", std::to_string(timeouts));
  ::testing::Test::RecordProperty("malformed", std::to_string(malformed));
  // Faults off: the link is clean again.
  emu.control().faults_enabled = false;
  EXPECT_EQ(c.inputs(), clean);
}

}  // namespace
}  // namespace lamina
