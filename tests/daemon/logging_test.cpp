#include "daemon/logging.hpp"

#include <gtest/gtest.h>

namespace lamina::daemon {
namespace {

TEST(Logging, ParsesEveryConfigLevelName) {
  EXPECT_EQ(parse_log_level("debug"), spdlog::level::debug);
  EXPECT_EQ(parse_log_level("warn"), spdlog::level::warn);
  EXPECT_EQ(parse_log_level("error"), spdlog::level::err);
  EXPECT_THROW(parse_log_level("verbose"), LogLevelError);
}

TEST(Logging, LoggerHonoursItsLevel) {
  auto log = make_stderr_logger("test", spdlog::level::warn);
  EXPECT_FALSE(log->should_log(spdlog::level::info));
  EXPECT_TRUE(log->should_log(spdlog::level::err));
}

}  // namespace
}  // namespace lamina::daemon
