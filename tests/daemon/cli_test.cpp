#include "daemon/cli.hpp"

#include <gtest/gtest.h>

namespace lamina::daemon {
namespace {

TEST(CommandLine, ParsesTheDocumentedFlags) {
  const auto line = parse_command_line({"--config", "config/demo.toml", "--once", "--out", "out/demo"});
  EXPECT_EQ(line.config_path, "config/demo.toml");
  EXPECT_TRUE(line.once);
  ASSERT_TRUE(line.out_dir);
  EXPECT_EQ(*line.out_dir, "out/demo");
}

TEST(CommandLine, ConfigIsRequiredUnlessAskingForHelp) {
  EXPECT_THROW(parse_command_line({"--once"}), CommandLineError);
  EXPECT_TRUE(parse_command_line({"--help"}).help);
  EXPECT_TRUE(parse_command_line({"--version"}).version);
}

TEST(CommandLine, NamesTheBadArgument) {
  try {
    parse_command_line({"--config", "a.toml", "--frobnicate"});
    FAIL() << "expected an error";
  } catch (const CommandLineError& e) {
    EXPECT_NE(std::string(e.what()).find("--frobnicate"), std::string::npos);
  }
  EXPECT_THROW(parse_command_line({"--config"}), CommandLineError);
}

TEST(CommandLine, StartKeepsServingAndTimeScaleOverridesTheSim) {
  const auto line = parse_command_line({"--config", "c.toml", "--start", "--time-scale", "800", "--out", "o"});
  EXPECT_TRUE(line.start);
  EXPECT_FALSE(line.once);
  ASSERT_TRUE(line.time_scale);
  EXPECT_EQ(*line.time_scale, 800.0);
  EXPECT_EQ(*parse_command_line({"--config", "c.toml", "--time-scale", "0"}).time_scale, 0.0);
  EXPECT_FALSE(parse_command_line({"--config", "c.toml"}).time_scale);
}

TEST(CommandLine, RefusesABadTimeScaleAndOnceWithStart) {
  for (const char* bad : {"", "-1", "fast", "12x", "nan", "inf", "2e6"}) {
    try {
      parse_command_line({"--config", "c.toml", "--time-scale", bad});
      ADD_FAILURE() << "accepted --time-scale '" << bad << "'";
    } catch (const CommandLineError& e) {
      EXPECT_NE(std::string(e.what()).find("--time-scale"), std::string::npos) << e.what();
    }
  }
  EXPECT_THROW(parse_command_line({"--config", "c.toml", "--time-scale"}), CommandLineError);
  EXPECT_THROW(parse_command_line({"--config", "c.toml", "--once", "--start"}), CommandLineError);
}

}  // namespace
}  // namespace lamina::daemon
