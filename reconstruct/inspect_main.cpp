// lamina-inspect MESH NOMINAL [--tolerance L,U] [--align none|best-fit] [--report R.json] [--out OUT.ply]
// The deviation of a scanned mesh from its CAD nominal (DESIGN.md sections
// 4.1, 4.9): each vertex's signed distance to the nominal after the
// alignment, statistics per level and overall, the nominal's parts the scan
// did not reach, and the mesh coloured by deviation.
//
// Exit status: 0 done (whether or not the part is within tolerance); 2 bad
// command line; 3 bad input (an unreadable mesh or nominal, no overlap); 4 an
// output file could not be written. On failure, one line on stderr says what.

#include <algorithm>
#include <charconv>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <fstream>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json.hpp>

#include "lamina/version.hpp"
#include "reconstruct/inspect.hpp"
#include "reconstruct/inspection_output.hpp"
#include "reconstruct/mesh_io.hpp"
#include "reconstruct/nominal.hpp"

namespace {

namespace rc = lamina::reconstruct;
using Clock = std::chrono::steady_clock;

constexpr const char* k_usage =
    "usage: lamina-inspect MESH NOMINAL [--tolerance L,U] [--align none|best-fit] [--report R.json] [--out OUT.ply]\n"
    "\n"
    "Compares the scanned MESH (a Lamina skin, or any mesh) with its CAD NOMINAL (STL, PLY, OFF\n"
    "or OBJ, mm): the signed deviation of every vertex (positive: excess material), statistics\n"
    "per level and overall, the parts of the nominal the scan did not reach.\n"
    "\n"
    "  --tolerance L,U     tolerance band, mm (default -0.1,0.1)\n"
    "  --align none|best-fit\n"
    "                      none: the nominal stays where it is placed (default); best-fit: ICP,\n"
    "                      point to plane, from the placement and from the principal axes\n"
    "  --start placement|principal-axes|auto\n"
    "                      where best-fit starts (default auto: both, the placement unless\n"
    "                      the other fits clearly better)\n"
    "  --place X,Y,Z       move the nominal so that its bounding-box bottom centre is here, mm\n"
    "                      (as [inspect] place and lamina-sim --place); default: as in its file\n"
    "  --coverage-radius R a nominal point within R mm of a vertex is measured (default: the\n"
    "                      larger of the level spacing and the vertex spacing)\n"
    "  --report R.json     write the report's inspection section (DESIGN.md 4.9)\n"
    "  --out OUT.ply       write the mesh coloured by deviation (quality + RGB)\n"
    "  --csv FILE.csv      write level,x,y,z,deviation_mm per vertex\n"
    "  --help, --version\n";

constexpr int k_exit_usage = 2, k_exit_bad_input = 3, k_exit_output = 4;

struct Options {
  std::string mesh, nominal, report, out, csv;
  rc::InspectOptions inspect;
  std::optional<rc::Point3> place;
};

int fail(int status, const std::string& message) {
  std::string line = message;
  for (char& c : line)
    if (c == '\n' || c == '\r') c = ' ';
  std::fprintf(stderr, "lamina-inspect: %s\n", line.c_str());
  return status;
}

/// "a,b[,c]" into exactly `count` finite numbers.
bool parse_numbers(std::string_view text, std::size_t count, std::vector<double>& out) {
  out.clear();
  while (true) {
    const auto comma = text.find(',');
    const std::string_view item = text.substr(0, comma);
    double value = 0;
    const auto [end, error] = std::from_chars(item.data(), item.data() + item.size(), value);
    if (error != std::errc() || end != item.data() + item.size() || item.empty() || !std::isfinite(value)) return false;
    out.push_back(value);
    if (comma == std::string_view::npos) break;
    text.remove_prefix(comma + 1);
  }
  return out.size() == count;
}

bool write_file(const std::string& path, const std::string& bytes) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  out.close();
  return static_cast<bool>(out);
}

double median_edge(const rc::TriangleMesh& mesh) {
  std::vector<double> lengths;
  lengths.reserve(mesh.triangles.size());
  for (const auto& t : mesh.triangles) {
    const auto& a = mesh.vertices[t[0]];
    const auto& b = mesh.vertices[t[1]];
    lengths.push_back(std::hypot(a.x - b.x, a.y - b.y, a.z - b.z));
  }
  if (lengths.empty()) return 0;
  auto mid = lengths.begin() + static_cast<std::ptrdiff_t>(lengths.size() / 2);
  std::nth_element(lengths.begin(), mid, lengths.end());
  return *mid;
}

int run(Options& options) {
  const auto start = Clock::now();
  if (!options.out.empty() && rc::mesh_format_from_path(options.out) != rc::MeshFormat::ply)
    return fail(k_exit_usage, options.out + ": --out writes a PLY file (give it the .ply extension)");
  rc::TriangleMesh mesh;
  try {
    mesh = rc::read_mesh_file(options.mesh);
  } catch (const rc::MeshIoError& e) {
    return fail(k_exit_bad_input, e.what());
  }
  rc::TriangleMesh nominal_mesh;
  try {
    nominal_mesh = rc::read_mesh_file(options.nominal);
  } catch (const rc::MeshIoError& e) {
    return fail(k_exit_bad_input, e.what());
  }
  if (options.place) nominal_mesh = rc::place_mesh(std::move(nominal_mesh), *options.place);

  rc::Inspection inspection;
  std::vector<double> vertex_deviation;
  try {
    const rc::Nominal nominal(nominal_mesh, options.nominal);
    const rc::InspectionInput input = rc::probe_points_of_mesh(mesh);
    if (options.inspect.coverage_radius_mm == 0)
      options.inspect.coverage_radius_mm = std::max(rc::default_coverage_radius(input), median_edge(mesh));
    inspection = rc::inspect(nominal, input, options.inspect);
    for (const auto& note : nominal.report().notes) inspection.warnings.push_back(options.nominal + ": " + note);
    // The coloured mesh: every vertex's deviation under the same transform.
    std::vector<rc::ProbePoint> vertices;
    vertices.reserve(mesh.vertices.size());
    for (const auto& v : mesh.vertices) vertices.push_back({v, 0});
    for (const auto& d : rc::deviations(nominal, vertices, inspection.transform)) vertex_deviation.push_back(d.deviation);
  } catch (const rc::InspectionError& e) {
    return fail(k_exit_bad_input, e.what());
  }

  if (!options.out.empty() &&
      !write_file(options.out, rc::encode_deviation_ply(mesh, vertex_deviation, inspection.tolerance)))
    return fail(k_exit_output, options.out + ": cannot write the coloured mesh");
  if (!options.csv.empty() && !write_file(options.csv, rc::inspection_csv(inspection)))
    return fail(k_exit_output, options.csv + ": cannot write the CSV");
  if (!options.report.empty()) {
    nlohmann::json report;
    report["tool"] = std::string("lamina-inspect ") + lamina::k_version;
    report["mesh"] = options.mesh;
    report["inspection"] = rc::inspection_json(inspection, options.nominal);
    report["timings_ms"] = {{"total", std::chrono::duration<double, std::milli>(Clock::now() - start).count()}};
    if (!write_file(options.report, report.dump(2) + "\n"))
      return fail(k_exit_output, options.report + ": cannot write the report");
  }
  const auto& s = inspection.overall;
  std::printf("%s: %zu points, deviation %.4f .. %.4f mm, mean %.4f, sigma %.4f, rms %.4f; %.1f%% within [%g, %g]%s; "
              "not measured %.1f mm2 in %zu region(s)",
              options.mesh.c_str(), s.count, s.min, s.max, s.mean, s.sigma, s.rms, 100 * s.within_tolerance,
              inspection.tolerance.lower, inspection.tolerance.upper,
              s.within_tolerance == 1.0 ? " (in tolerance)" : " (OUT of tolerance)",
              inspection.coverage.not_measured_area_mm2, inspection.coverage.regions.size());
  if (inspection.alignment == rc::Alignment::best_fit)
    std::printf("; best fit from %s: %d iterations, rms %.4f mm, rotation %.4f deg, translation %.4f %.4f %.4f mm",
                std::string(rc::to_string(inspection.fit.start)).c_str(), inspection.fit.iterations,
                inspection.fit.rms_mm, inspection.transform.rotation_angle() * 180 / 3.14159265358979323846,
                inspection.transform.offset().x, inspection.transform.offset().y, inspection.transform.offset().z);
  std::printf("\n");
  for (const auto& w : inspection.warnings) std::fprintf(stderr, "lamina-inspect: warning: %s\n", w.c_str());
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  Options options;
  std::vector<std::string> positional;
  std::vector<double> numbers;
  for (int i = 1; i < argc; ++i) {
    const std::string_view arg = argv[i];
    auto value = [&](std::string& into) -> bool {
      if (i + 1 >= argc) return false;
      into = argv[++i];
      return true;
    };
    std::string text;
    if (arg == "--help" || arg == "-h") {
      std::fputs(k_usage, stdout);
      return 0;
    }
    if (arg == "--version") {
      std::printf("lamina-inspect %s\n", lamina::k_version);
      return 0;
    }
    if (arg == "--tolerance") {
      if (!value(text) || !parse_numbers(text, 2, numbers))
        return fail(k_exit_usage, "--tolerance needs L,U: two numbers in mm, lower first (e.g. -0.1,0.1)");
      options.inspect.tolerance = {numbers[0], numbers[1]};
      try {
        rc::check_tolerance(options.inspect.tolerance);
      } catch (const rc::InspectionError& e) {
        return fail(k_exit_usage, std::string("--") + e.what());
      }
    } else if (arg == "--align") {
      const auto alignment = value(text) ? rc::alignment_from_name(text) : std::nullopt;
      if (!alignment) return fail(k_exit_usage, "--align needs none or best-fit");
      options.inspect.alignment = *alignment;
    } else if (arg == "--start") {
      if (!value(text)) return fail(k_exit_usage, "--start needs placement, principal-axes or auto");
      if (text == "placement") options.inspect.start = rc::FitStart::placement;
      else if (text == "principal-axes") options.inspect.start = rc::FitStart::principal_axes;
      else if (text == "auto") options.inspect.start = rc::FitStart::automatic;
      else return fail(k_exit_usage, "--start needs placement, principal-axes or auto, not '" + text + "'");
    } else if (arg == "--place") {
      if (!value(text) || !parse_numbers(text, 3, numbers)) return fail(k_exit_usage, "--place needs X,Y,Z in mm");
      options.place = rc::Point3{numbers[0], numbers[1], numbers[2]};
    } else if (arg == "--coverage-radius") {
      if (!value(text) || !parse_numbers(text, 1, numbers) || !(numbers[0] > 0))
        return fail(k_exit_usage, "--coverage-radius needs a positive number of mm");
      options.inspect.coverage_radius_mm = numbers[0];
    } else if (arg == "--report") {
      if (!value(options.report)) return fail(k_exit_usage, "--report needs a file name");
    } else if (arg == "--out") {
      if (!value(options.out)) return fail(k_exit_usage, "--out needs a file name");
    } else if (arg == "--csv") {
      if (!value(options.csv)) return fail(k_exit_usage, "--csv needs a file name");
    } else if (arg.starts_with("--")) {
      return fail(k_exit_usage, "unknown option '" + std::string(arg) + "' (try --help)");
    } else {
      positional.emplace_back(arg);
    }
  }
  if (positional.size() != 2) return fail(k_exit_usage, "expected MESH and NOMINAL (try --help)");
  options.mesh = positional[0];
  options.nominal = positional[1];
  try {
    return run(options);
  } catch (const std::exception& e) {  // a bug, not bad input: still one line, never a crash
    return fail(1, std::string("internal error: ") + e.what());
  }
}
