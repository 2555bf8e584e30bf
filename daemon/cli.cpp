#include "daemon/cli.hpp"

#include <boost/program_options.hpp>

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

namespace {

/// --time-scale's text as a number from 0 to 1e6, the whole of it.
double time_scale_of(const std::string& text) {
  std::size_t used = 0;
  double k = -1;
  try {
    k = std::stod(text, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used != text.size() || !(k >= 0 && k <= 1e6))
    throw CommandLineError("--time-scale needs a number from 0 to 1000000, not '" + text + "'");
  return k;
}

}  // namespace

CommandLine parse_command_line(const std::vector<std::string>& args) {
  namespace po = boost::program_options;
  CommandLine line;
  std::string out_dir, log_level, time_scale;
  po::options_description options;
  options.add_options()                                          //
      ("help,h", po::bool_switch(&line.help))                   //
      ("version", po::bool_switch(&line.version))               //
      ("config", po::value(&line.config_path))                  //
      ("once", po::bool_switch(&line.once))                     //
      ("start", po::bool_switch(&line.start))                   //
      ("out", po::value(&out_dir))                              //
      ("time-scale", po::value(&time_scale))                    //
      ("log-level", po::value(&log_level));
  po::variables_map values;
  try {
    // Whole option names only: --conf is no --config.
    const int style = po::command_line_style::default_style & ~po::command_line_style::allow_guessing;
    po::store(po::command_line_parser(args).options(options).style(style).run(), values);
    po::notify(values);
  } catch (const po::error& e) {
    throw CommandLineError(e.what());
  }
  if (values.count("out")) line.out_dir = out_dir;
  if (values.count("log-level")) line.log_level = log_level;
  if (values.count("time-scale")) line.time_scale = time_scale_of(time_scale);
  if (!line.help && !line.version && line.config_path.empty()) throw CommandLineError("--config FILE is required");
  if (line.once && line.start)
    throw CommandLineError("--once and --start: give one (both start the scan; --once exits when it ends)");
  return line;
}

}  // namespace lamina::daemon
