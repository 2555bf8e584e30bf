#pragma once
// The one logging path (spdlog). main builds loggers; libraries receive a
// std::shared_ptr<spdlog::logger> and never print.

#include <memory>
#include <stdexcept>
#include <string>
#include <string_view>

#include <spdlog/logger.h>

namespace lamina::daemon {

/// Thrown for a log level name spdlog does not know.
struct LogLevelError : std::invalid_argument {
  using std::invalid_argument::invalid_argument;
};

/// trace|debug|info|warn|error|critical|off
spdlog::level::level_enum parse_log_level(std::string_view name);

/// A logger named `name` writing to stderr at `level`.
std::shared_ptr<spdlog::logger> make_stderr_logger(const std::string& name, spdlog::level::level_enum level);

}  // namespace lamina::daemon
