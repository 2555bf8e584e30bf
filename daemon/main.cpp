// laminad: wires the parts and runs the io_context (DESIGN.md section 2).

#include <cstdio>
#include <string>
#include <vector>

#include "daemon/cli.hpp"
#include "daemon/logging.hpp"
#include "lamina/version.hpp"

int main(int argc, char** argv) {
  using namespace lamina::daemon;
  CommandLine line;
  try {
    line = parse_command_line(std::vector<std::string>(argv + 1, argv + argc));
    if (line.log_level) (void)parse_log_level(*line.log_level);
  } catch (const std::invalid_argument& e) {
    std::fprintf(stderr, "laminad: %s (try --help)\n", e.what());
    return 2;
  }
  if (line.help) {
    std::fputs(k_laminad_usage, stdout);
    return 0;
  }
  if (line.version) {
    std::printf("laminad %s\n", lamina::k_version);
    return 0;
  }
  auto log = make_stderr_logger("laminad", line.log_level ? parse_log_level(*line.log_level) : spdlog::level::info);
  log->error("scanning is not implemented yet: cannot run {}", line.config_path);
  return 3;
}
