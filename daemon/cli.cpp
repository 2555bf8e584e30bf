#include "daemon/cli.hpp"

namespace lamina::daemon {

const char* const k_laminad_usage =
    "usage: laminad --config FILE [--once | --start] [--out DIR] [--time-scale K] [--log-level LEVEL]\n"
    "\n"
    "Drives the configured machine, reconstructs the surface level by level and serves\n"
    "the HTTP/WebSocket API (default http://127.0.0.1:8470).\n"
    "\n"
    "  --config FILE      the TOML configuration (see config/)\n"
    "  --once             start the configured scan at once and exit when it ends\n"
    "                     (0 when done, non-zero on a fault)\n"
    "  --start            start the configured scan at once (or resume an unfinished\n"
    "                     one) and keep serving after it ends, until a signal\n"
    "  --out DIR          where --once or --start writes mesh.ply and report.json;\n"
    "                     those of an earlier run are removed first, so they are\n"
    "                     there only when this scan is done\n"
    "  --time-scale K     the in-process simulated machine (machine.driver = \"sim\")\n"
    "                     runs machine time K times faster than real time; 0: no\n"
    "                     waiting at all (overrides [sim] time_scale)\n"
    "  --log-level LEVEL  trace|debug|info|warn|error|critical|off\n"
    "  --help             show this text\n"
    "  --version          show the version\n";

CommandLine parse_command_line(const std::vector<std::string>& args) {
  CommandLine line;
  auto value_of = [&](std::size_t& i) -> const std::string& {
    if (i + 1 >= args.size()) throw CommandLineError(args[i] + " needs a value");
    return args[++i];
  };
  for (std::size_t i = 0; i < args.size(); ++i) {
    const std::string& arg = args[i];
    if (arg == "--help" || arg == "-h") {
      line.help = true;
    } else if (arg == "--version") {
      line.version = true;
    } else if (arg == "--config") {
      line.config_path = value_of(i);
    } else if (arg == "--once") {
      line.once = true;
    } else if (arg == "--start") {
      line.start = true;
    } else if (arg == "--time-scale") {
      const std::string& text = value_of(i);
      std::size_t used = 0;
      double k = -1;
      try {
        k = std::stod(text, &used);
      } catch (const std::exception&) {
        used = 0;
      }
      if (used != text.size() || !(k >= 0 && k <= 1e6))
        throw CommandLineError("--time-scale needs a number from 0 to 1000000, not '" + text + "'");
      line.time_scale = k;
    } else if (arg == "--out") {
      line.out_dir = value_of(i);
    } else if (arg == "--log-level") {
      line.log_level = value_of(i);
    } else {
      throw CommandLineError("unknown argument '" + arg + "'");
    }
  }
  if (!line.help && !line.version && line.config_path.empty()) throw CommandLineError("--config FILE is required");
  if (line.once && line.start)
    throw CommandLineError("--once and --start: give one (both start the scan; --once exits when it ends)");
  return line;
}

}  // namespace lamina::daemon
