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

}  // namespace
}  // namespace lamina::daemon
