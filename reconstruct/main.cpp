// lamina-reconstruct IN.contours OUT.(ply|off|obj|stl) [--report R.json]
// Offline reconstruction of a contour file (DESIGN.md sections 4.1, 4.2).
//
// Exit status: 0 done; 2 bad command line; 3 bad input (the contour file or
// its geometry); 4 an output file could not be written. On failure, one line
// on stderr says what and where ("IN:LINE: ...").

#include <chrono>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <fstream>
#include <string>
#include <string_view>
#include <vector>

#include <boost/program_options.hpp>
#include <nlohmann/json.hpp>

#include "lamina/version.hpp"
#include "reconstruct/contour_file.hpp"
#include "reconstruct/mesh_check.hpp"
#include "reconstruct/mesh_io.hpp"
#include "reconstruct/report_json.hpp"
#include "reconstruct/skin.hpp"

namespace {

namespace rc = lamina::reconstruct;
using Clock = std::chrono::steady_clock;

constexpr const char* k_usage =
    "usage: lamina-reconstruct IN.contours OUT.(ply|off|obj|stl) [--report R.json]\n"
    "\n"
    "Reconstructs a closed surface from the planar contours in IN (format: DESIGN.md 4.2)\n"
    "and writes it to OUT; the extension picks the format.\n"
    "\n"
    "  --report R.json  write per-slab transitions, topology, area, volume and timings\n"
    "  --help           show this text\n"
    "  --version        show the version\n";

constexpr int k_exit_usage = 2, k_exit_bad_input = 3, k_exit_output = 4;

struct Options {
  std::string input, output, report;
};

double milliseconds_since(Clock::time_point start) {
  return std::chrono::duration<double, std::milli>(Clock::now() - start).count();
}

int fail(int status, const std::string& message) {
  std::fprintf(stderr, "lamina-reconstruct: %s\n", message.c_str());
  return status;
}

struct Timings {
  double read_ms = 0, reconstruct_ms = 0, check_ms = 0, write_ms = 0, total_ms = 0;
};

nlohmann::json make_report(const Options& options, const rc::Reconstruction& result, const rc::MeshCheck& check,
                           const Timings& timings) {
  nlohmann::json report = rc::skin_report_json(result.report, &check);
  report["tool"] = std::string("lamina-reconstruct ") + lamina::k_version;
  report["input"] = options.input;
  report["output"] = options.output;
  report["timings_ms"] = {{"read", timings.read_ms},
                          {"reconstruct", timings.reconstruct_ms},
                          {"check", timings.check_ms},
                          {"write", timings.write_ms},
                          {"total", timings.total_ms}};
  return report;
}

/// "IN:LINE: message" for a reconstruction error, with the most precise line known.
std::string describe(const std::string& input, const rc::Error& error) {
  const std::size_t line = error.contour_line != 0 ? error.contour_line : error.level_line;
  std::string message = error.message.empty() ? rc::to_string(error.code) : error.message;
  for (char& c : message)
    if (c == '\n' || c == '\r') c = ' ';  // one line, whatever the message holds
  return input + (line != 0 ? ":" + std::to_string(line) : std::string()) + ": " + message;
}

int run(const Options& options) {
  const auto start = Clock::now();
  Timings timings;
  if (!rc::mesh_format_from_path(options.output))
    return fail(k_exit_usage, options.output + ": unknown mesh format '" +
                                  std::filesystem::path(options.output).extension().string() +
                                  "' (use .ply, .off, .obj or .stl)");

  rc::ContourSet contours;
  try {
    contours = rc::read_contour_file(options.input);
  } catch (const rc::ContourFileError& e) {
    return fail(k_exit_bad_input, e.what());
  }
  timings.read_ms = milliseconds_since(start);

  auto t = Clock::now();
  auto result = rc::reconstruct(contours);
  if (!result) return fail(k_exit_bad_input, describe(options.input, result.error()));
  timings.reconstruct_ms = milliseconds_since(t);

  t = Clock::now();
  try {
    rc::write_mesh_file(result.value().mesh, options.output);
  } catch (const rc::MeshIoError& e) {
    return fail(k_exit_output, e.what());
  }
  timings.write_ms = milliseconds_since(t);

  // The slabs were checked for self-intersections as they were built: the
  // mesh is not tested again pair by pair (see check_skin).
  t = Clock::now();
  const rc::MeshCheck check = rc::check_skin(result.value().mesh, result.value().report);
  timings.check_ms = milliseconds_since(t);

  if (!options.report.empty()) {
    timings.total_ms = milliseconds_since(start);
    const std::string text = make_report(options, result.value(), check, timings).dump(2) + "\n";
    std::ofstream out(options.report, std::ios::binary | std::ios::trunc);
    out << text;
    out.close();
    if (!out) return fail(k_exit_output, options.report + ": cannot write the report");
  }
  std::printf("%s: %zu levels, %zu triangles, %zu component(s), genus %ld, %s%s, %zu ambiguous slab(s)\n",
              options.output.c_str(), result.value().report.levels.size(), check.triangles, check.components,
              check.genus, check.closed ? "closed" : "open", check.manifold ? " manifold" : " NOT manifold",
              result.value().report.ambiguous_slabs);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  namespace po = boost::program_options;
  Options options;
  std::vector<std::string> positional;
  bool help = false, version = false;
  po::options_description named;
  named.add_options()                                  //
      ("help,h", po::bool_switch(&help))              //
      ("version", po::bool_switch(&version))          //
      ("report", po::value(&options.report))          //
      ("files", po::value(&positional)->composing());
  po::positional_options_description files;
  files.add("files", -1);
  try {
    const int style = po::command_line_style::default_style & ~po::command_line_style::allow_guessing;
    po::variables_map values;
    po::store(po::command_line_parser(argc, argv).options(named).positional(files).style(style).run(), values);
    po::notify(values);
  } catch (const po::invalid_command_line_syntax& e) {
    // The message this tool has always given (scripts match it).
    if (e.kind() == po::invalid_syntax::missing_parameter && e.get_option_name() == "--report")
      return fail(k_exit_usage, "--report needs a file name (try --help)");
    return fail(k_exit_usage, std::string(e.what()) + " (try --help)");
  } catch (const po::error& e) {
    return fail(k_exit_usage, std::string(e.what()) + " (try --help)");
  }
  if (help) {
    std::fputs(k_usage, stdout);
    return 0;
  }
  if (version) {
    std::printf("lamina-reconstruct %s\n", lamina::k_version);
    return 0;
  }
  if (positional.size() != 2)
    return fail(k_exit_usage, "expected IN.contours and OUT.(ply|off|obj|stl) (try --help)");
  options.input = positional[0];
  options.output = positional[1];
  try {
    return run(options);
  } catch (const std::exception& e) {  // a bug, not bad input: still one line, never a crash
    return fail(1, std::string("internal error: ") + e.what());
  }
}
