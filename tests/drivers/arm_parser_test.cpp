#include "drivers/arm_parser.hpp"

#include <string>
#include <vector>

#include <gtest/gtest.h>

namespace lamina::drivers::arm {
namespace {

std::vector<Line> feed(const std::string& input, std::size_t chunk, std::size_t& bad) {
  StreamParser parser;
  std::vector<Line> lines;
  bad = 0;
  for (std::size_t at = 0; at < input.size(); at += chunk) {
    const char* p = input.data() + at;
    const char* end = input.data() + std::min(input.size(), at + chunk);
    while (p != end) {
      Line line;
      const auto r = parser.parse(p, end, line);
      EXPECT_GT(r.consumed, 0u);
      p += r.consumed;
      if (r.status == ParseStatus::complete) lines.push_back(line);
      if (r.status == ParseStatus::bad) ++bad;
    }
  }
  return lines;
}

TEST(ArmParser, SamplesAndMessagesLineByLine) {
  const std::string stream = "# arm ready\r\nP 0 1.5 -2 30.25 0\r\n\r\nP 10\t1.6  -2.1 30.25 1\nP 20 1.7 -2.2 30.25 3\r\n";
  for (std::size_t chunk : {1u, 5u, 1000u}) {
    std::size_t bad = 0;
    const auto lines = feed(stream, chunk, bad);
    EXPECT_EQ(bad, 0u);
    ASSERT_EQ(lines.size(), 4u);
    EXPECT_EQ(lines[0].kind, LineKind::message);
    EXPECT_EQ(lines[0].text, "arm ready");
    EXPECT_EQ(lines[1].sample.position, (Vec3{1.5, -2, 30.25}));
    EXPECT_EQ(lines[2].sample.t_ms, 10);
    EXPECT_EQ(lines[2].sample.buttons, k_button_take_point);
    EXPECT_EQ(lines[3].sample.buttons, k_button_take_point | k_button_end_of_level);
  }
}

TEST(ArmParser, MalformedLinesAreBadAndDoNotStopTheStream) {
  std::size_t bad = 0;
  const auto lines = feed("P 1 2 3\nQ 0 0 0 0 0\nP 1 2 3 4 -1\nP 1 2 3 4 5 6\nP -5 0 0 0 0\nP nan 0 0 0 0\nP 5 0 0 0 2\n", 4, bad);
  EXPECT_EQ(bad, 6u);
  ASSERT_EQ(lines.size(), 1u);
  EXPECT_EQ(lines[0].sample.buttons, k_button_end_of_level);
}

TEST(ArmParser, AnOverlongLineIsOneBadLine) {
  std::size_t bad = 0;
  const auto lines = feed(std::string(1000, '7') + "\nP 1 0 0 0 0\n", 64, bad);
  EXPECT_EQ(bad, 1u);
  EXPECT_EQ(lines.size(), 1u);
}

}  // namespace
}  // namespace lamina::drivers::arm
