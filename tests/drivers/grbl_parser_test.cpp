#include "drivers/grbl_parser.hpp"

#include <string>
#include <vector>

#include <gtest/gtest.h>

namespace lamina::drivers::grbl {
namespace {

struct Parsed {
  std::vector<Message> messages;
  std::size_t bad = 0;
};

/// Feed `input` in chunks of `chunk` bytes, as a serial port would deliver it.
Parsed feed(const std::string& input, std::size_t chunk) {
  ReplyParser parser;
  Parsed out;
  for (std::size_t at = 0; at < input.size(); at += chunk) {
    const char* p = input.data() + at;
    const char* end = input.data() + std::min(input.size(), at + chunk);
    while (p != end) {
      Message m;
      const auto r = parser.parse(p, end, m);
      EXPECT_GT(r.consumed, 0u);
      EXPECT_LE(r.consumed, static_cast<std::size_t>(end - p));
      p += r.consumed;
      if (r.status == ParseStatus::complete) out.messages.push_back(m);
      if (r.status == ParseStatus::bad) ++out.bad;
    }
  }
  return out;
}

TEST(GrblParser, ParsesAGrblSessionWhateverTheChunking) {
  const std::string session =
      "\r\nGrbl 1.1h ['$' for help]\r\n[MSG:'$H'|'$X' to unlock]\r\nok\r\nerror:9\r\nALARM:5\r\n"
      "<Hold:0|MPos:1.000,-2.500,30.125|FS:300,0|Pn:P>\r\n[PRB:10.000,20.000,5.001:1]\r\n$130=300.000\r\n"
      "[GC:G0 G54 G17 G21 G90 G94 M5 M9 T0 F0 S0]\r\n";
  for (std::size_t chunk : {1u, 2u, 7u, 64u, 4096u}) {
    const auto parsed = feed(session, chunk);
    ASSERT_EQ(parsed.bad, 0u) << "chunk " << chunk;
    ASSERT_EQ(parsed.messages.size(), 9u) << "chunk " << chunk;
    const auto& m = parsed.messages;
    EXPECT_EQ(m[0].kind, MessageKind::banner);
    EXPECT_EQ(m[0].text, "1.1h");
    EXPECT_EQ(m[1].kind, MessageKind::feedback);
    EXPECT_EQ(m[1].text, "'$H'|'$X' to unlock");
    EXPECT_EQ(m[2].kind, MessageKind::ok);
    EXPECT_EQ(m[3].kind, MessageKind::error);
    EXPECT_EQ(m[3].code, 9);
    EXPECT_EQ(m[4].kind, MessageKind::alarm);
    EXPECT_EQ(m[4].code, 5);
    ASSERT_EQ(m[5].kind, MessageKind::status);
    EXPECT_EQ(m[5].status.state, MachineState::hold);
    EXPECT_EQ(m[5].status.substate, 0);
    EXPECT_TRUE(m[5].status.has_machine_position);
    EXPECT_EQ(m[5].status.machine_position, (Vec3{1.0, -2.5, 30.125}));
    EXPECT_DOUBLE_EQ(m[5].status.feed_mm_per_min, 300);
    EXPECT_TRUE(m[5].status.probe_pin);
    ASSERT_EQ(m[6].kind, MessageKind::probe);
    EXPECT_TRUE(m[6].probe_success);
    EXPECT_EQ(m[6].probe_position, (Vec3{10, 20, 5.001}));
    EXPECT_EQ(m[7].kind, MessageKind::setting);
    EXPECT_EQ(m[7].code, 130);
    EXPECT_DOUBLE_EQ(m[7].value, 300);
    EXPECT_EQ(m[8].kind, MessageKind::info);
    EXPECT_EQ(m[8].tag, "GC");
  }
}

TEST(GrblParser, AMissedProbeAndWorkPositionsAreUnderstood) {
  const auto miss = parse_line("[PRB:0.000,0.000,-1.000:0]");
  ASSERT_TRUE(miss);
  EXPECT_FALSE(miss->probe_success);
  const auto wpos = parse_line("<Run|WPos:1.000,2.000,3.000|Bf:15,128|FS:500,0|WCO:10.000,10.000,0.000>");
  ASSERT_TRUE(wpos);
  EXPECT_EQ(wpos->status.state, MachineState::run);
  EXPECT_EQ(wpos->status.machine_position, (Vec3{11, 12, 3}));
  EXPECT_EQ(wpos->status.planner_blocks_free, 15);
  EXPECT_EQ(wpos->status.rx_bytes_free, 128);
}

TEST(GrblParser, AWorkPositionPlusOffsetBeyondADoubleIsBad) {
  // Found by fuzz_grbl_parser: each number is finite, their sum is not.
  EXPECT_FALSE(parse_line("<Idle|WPos:1e308,0,0|WCO:1e308,0,0>"));
  EXPECT_FALSE(parse_line("<Idle|WPos:0,0,-1e308|WCO:0,0,-1e308>"));
  EXPECT_TRUE(parse_line("<Idle|WPos:1e308,0,0|WCO:-1e308,0,0>"));
}

TEST(GrblParser, GarbageIsBadAndTheNextLineStillParses) {
  const auto parsed = feed("oj\r\n<Idle|MPos:1.0,2.0>\r\nerror:\r\nALARM:x\r\n[PRB:1,2,3:7]\r\n<Idel|MPos:0,0,0>\r\nok\r\n", 3);
  EXPECT_EQ(parsed.bad, 6u);
  ASSERT_EQ(parsed.messages.size(), 1u);
  EXPECT_EQ(parsed.messages[0].kind, MessageKind::ok);
}

TEST(GrblParser, AnEndlessLineIsCutAndReportedOnce) {
  std::string flood(5000, 'x');
  flood += "\nok\n";
  const auto parsed = feed(flood, 100);
  EXPECT_EQ(parsed.bad, 1u);
  ASSERT_EQ(parsed.messages.size(), 1u);
  EXPECT_EQ(parsed.messages[0].kind, MessageKind::ok);
}

TEST(GrblParser, PartialLinesWaitForTheirEnd) {
  ReplyParser parser;
  Message m;
  const std::string part = "[PRB:1.000,2.0";
  auto r = parser.parse(part.data(), part.data() + part.size(), m);
  EXPECT_EQ(r.status, ParseStatus::need_more);
  EXPECT_EQ(r.consumed, part.size());
  const std::string rest = "00,3.000:1]\r\nok\r\n";
  r = parser.parse(rest.data(), rest.data() + rest.size(), m);
  ASSERT_EQ(r.status, ParseStatus::complete);
  EXPECT_EQ(r.consumed, rest.find("ok"));
  EXPECT_EQ(m.probe_position, (Vec3{1, 2, 3}));
}

TEST(GrblParser, MeaningsFollowGrblsTables) {
  EXPECT_NE(std::string(grbl_error_meaning(9)).find("locked out"), std::string::npos);
  EXPECT_NE(std::string(grbl_alarm_meaning(5)).find("Probe fail"), std::string::npos);
  EXPECT_NE(std::string(grbl_alarm_meaning(1)).find("Hard limit"), std::string::npos);
  EXPECT_EQ(grbl_error_meaning(19), nullptr);
  EXPECT_EQ(grbl_alarm_meaning(10), nullptr);
}

}  // namespace
}  // namespace lamina::drivers::grbl
