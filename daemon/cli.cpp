#include "daemon/cli.hpp"

#include <boost/program_options.hpp>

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
  namespace po = boost::program_options;
  CommandLine line;
  std::string out_dir, log_level;
  po::options_description options;
  options.add_options()                                          //
      ("help,h", po::bool_switch(&line.help))                   //
      ("version", po::bool_switch(&line.version))               //
      ("config", po::value(&line.config_path))                  //
      ("once", po::bool_switch(&line.once))                     //
      ("out", po::value(&out_dir))                              //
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
  if (!line.help && !line.version && line.config_path.empty()) throw CommandLineError("--config FILE is required");
  return line;
}

}  // namespace lamina::daemon
