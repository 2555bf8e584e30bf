#pragma once
// laminad's command line: laminad --config FILE [--once | --start] [--out DIR]
// [--time-scale K] (DESIGN.md sections 4.1 and 4.7).

#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

namespace lamina::daemon {

struct CommandLine {
  std::string config_path;           ///< --config FILE (required to run)
  bool once = false;                 ///< --once: run the configured scan, then exit
  bool start = false;                ///< --start: start the configured scan at once and keep serving
  std::optional<std::string> out_dir;  ///< --out DIR
  std::optional<std::string> log_level;  ///< --log-level overrides [daemon] log_level
  std::optional<double> time_scale;  ///< --time-scale K overrides [sim] time_scale (0: no waiting)
  bool help = false;
  bool version = false;
};

/// Thrown for a bad command line; the message names the argument.
struct CommandLineError : std::invalid_argument {
  using std::invalid_argument::invalid_argument;
};

/// Parses argv[1..]; --help and --version short-circuit the checks.
CommandLine parse_command_line(const std::vector<std::string>& args);

extern const char* const k_laminad_usage;

}  // namespace lamina::daemon
