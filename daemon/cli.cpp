#include "daemon/cli.hpp"

namespace lamina::daemon {

const char* const k_laminad_usage =
    "usage: laminad --config FILE [--once] [--out DIR] [--log-level LEVEL]\n"
    "\n"
    "Drives the configured machine, reconstructs the surface level by level and serves\n"
    "the HTTP/WebSocket API (default http://127.0.0.1:8470).\n"
    "\n"
    "  --config FILE      the TOML configuration (see config/)\n"
    "  --once             start the configured scan at once and exit when it ends\n"
    "                     (0 when done, non-zero on a fault)\n"
    "  --out DIR          where --once writes mesh.ply and report.json; those of an\n"
    "                     earlier run are removed first, so they are there only when\n"
    "                     this scan is done\n"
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
    } else if (arg == "--out") {
      line.out_dir = value_of(i);
    } else if (arg == "--log-level") {
      line.log_level = value_of(i);
    } else {
      throw CommandLineError("unknown argument '" + arg + "'");
    }
  }
  if (!line.help && !line.version && line.config_path.empty()) throw CommandLineError("--config FILE is required");
  return line;
}

}  // namespace lamina::daemon
