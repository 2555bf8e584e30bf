// lamina-meshcheck: measures a scanned mesh against the part that was scanned,
// for the end-to-end scenarios (tests/scenarios/e2e_*.sh).
//
//   lamina-meshcheck MESH --object SPEC [--scale S] [--place X,Y,Z] [--precision MM]
//   lamina-meshcheck --describe --object SPEC [--scale S] [--place X,Y,Z]
//
// The part is built exactly as lamina-sim builds it (sim::Part::load with the
// same scale and placement, default place 150,150,0), so the distance is to
// the surface the simulated probe touched. Prints one JSON object on stdout:
// the invariants of MESH (reconstruct::check_mesh), the symmetric Hausdorff
// distance to the part, and the part's own figures under "object". With
// --describe, only the part (its bounding box lets a script pick a scale).
//
// Exit status: 0 measured (the caller judges the figures); 2 bad command
// line or unreadable input, with one line on stderr.

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <exception>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include <boost/program_options.hpp>
#include <nlohmann/json.hpp>

#include "reconstruct/mesh_check.hpp"
#include "reconstruct/mesh_io.hpp"
#include "sim/option_values.hpp"
#include "sim/part.hpp"

namespace {

namespace rc = lamina::reconstruct;
namespace sim = lamina::sim;

constexpr const char* k_usage =
    "usage: lamina-meshcheck MESH --object SPEC [--scale S] [--place X,Y,Z] [--precision MM]\n"
    "       lamina-meshcheck --describe --object SPEC [--scale S] [--place X,Y,Z]\n"
    "\n"
    "Checks MESH (PLY/OFF/OBJ/STL) and measures its distance to the part SPEC, built as\n"
    "lamina-sim builds it (a mesh file or a primitive such as sphere:40, torus:40,12).\n"
    "Prints one JSON object: vertices, triangles, closed, manifold, oriented, outward,\n"
    "self_intersections, components, genus, euler, volume, area, hausdorff_mm, and the\n"
    "part's own figures under \"object\".\n"
    "\n"
    "  --object SPEC     the true part (required)\n"
    "  --scale S         scale it by S first (default 1)\n"
    "  --place X,Y,Z     then put its bounding-box bottom centre here, mm (default 150,150,0)\n"
    "  --precision MM    the Hausdorff distance is exact to within MM (default 0.05)\n"
    "  --describe        print only the part's figures (no MESH)\n"
    "  --help            show this text\n";

constexpr int k_exit_bad_input = 2;

struct UsageError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

struct Options {
  std::string mesh, object;
  double scale = 1, precision_mm = 0.05;
  lamina::drivers::Vec3 place{150, 150, 0};  // lamina-sim's default
  bool describe = false;
};

Options parse(int argc, char** argv) {
  namespace po = boost::program_options;
  Options o;
  std::string scale, place, precision;
  std::vector<std::string> meshes;
  po::options_description named;
  named.add_options()                                  //
      ("object", po::value(&o.object))                //
      ("scale", po::value(&scale))                    //
      ("place", po::value(&place))                    //
      ("precision", po::value(&precision))            //
      ("describe", po::bool_switch(&o.describe))      //
      ("mesh", po::value(&meshes)->composing());
  po::positional_options_description positional;
  positional.add("mesh", -1);
  try {
    const int style = po::command_line_style::default_style & ~po::command_line_style::allow_guessing;
    po::variables_map values;
    po::store(po::command_line_parser(argc, argv).options(named).positional(positional).style(style).run(), values);
    po::notify(values);
  } catch (const po::error& e) {
    throw UsageError(std::string(e.what()) + " (try --help)");
  }
  if (!scale.empty()) {
    o.scale = lamina::sim::option_number("--scale", scale);
    if (!(o.scale > 0)) throw UsageError("--scale must be positive");
  }
  if (!place.empty()) {
    const auto v = lamina::sim::option_numbers("--place", place, ',', 3);
    o.place = {v[0], v[1], v[2]};
  }
  if (!precision.empty()) {
    o.precision_mm = lamina::sim::option_number("--precision", precision);
    if (!(o.precision_mm > 0)) throw UsageError("--precision must be positive");
  }
  if (meshes.size() > 1) throw UsageError("one MESH only (got '" + meshes[0] + "' and '" + meshes[1] + "')");
  if (!meshes.empty()) o.mesh = meshes[0];
  if (o.object.empty()) throw UsageError("--object is required (try --help)");
  if (o.describe && !o.mesh.empty()) throw UsageError("--describe takes no MESH");
  if (!o.describe && o.mesh.empty()) throw UsageError("MESH is required (try --help)");
  return o;
}

/// sim's mesh holds drivers::Vec3, reconstruct's Point3: same numbers, other type.
rc::TriangleMesh to_reconstruct(const sim::TriangleMesh& mesh) {
  rc::TriangleMesh out;
  out.vertices.reserve(mesh.vertices.size());
  for (const auto& v : mesh.vertices) out.vertices.push_back({v.x, v.y, v.z});
  out.triangles = mesh.triangles;
  return out;
}

nlohmann::json invariants(const rc::MeshCheck& c) {
  return {{"vertices", c.vertices},
          {"triangles", c.triangles},
          {"closed", c.closed},
          {"manifold", c.manifold},
          {"oriented", c.oriented},
          {"outward", c.outward},
          {"self_intersections", c.self_intersections},
          {"components", c.components},
          {"genus", c.genus},
          {"euler", c.euler_characteristic},
          {"volume", c.volume},
          {"area", c.area},
          {"boundary_edges", c.boundary_edges},
          {"non_manifold_edges", c.non_manifold_edges},
          {"non_manifold_vertices", c.non_manifold_vertices},
          {"degenerate_triangles", c.degenerate_triangles}};
}

/// The part's own figures. Not check_mesh: the primitives have ~300k
/// triangles and its self-intersection test takes a minute under ASan, while
/// Part::load has already refused a part that does not bound a volume. The
/// topology comes from the triangle list (V - E + F per edge-connected
/// component), which is what the scan's genus is compared with.
nlohmann::json describe(const sim::Part& part, const rc::TriangleMesh& mesh) {
  const std::size_t n = mesh.vertices.size();
  std::vector<std::uint32_t> root(n);
  for (std::uint32_t i = 0; i < n; ++i) root[i] = i;
  auto find = [&root](std::uint32_t v) {
    while (root[v] != v) v = root[v] = root[root[v]];
    return v;
  };
  std::vector<std::pair<std::uint32_t, std::uint32_t>> edges;
  edges.reserve(3 * mesh.triangles.size());
  double volume = 0;
  for (const auto& t : mesh.triangles) {
    for (int k = 0; k < 3; ++k) {
      const auto a = t[k], b = t[(k + 1) % 3];
      edges.emplace_back(std::min(a, b), std::max(a, b));
      root[find(a)] = find(b);
    }
    const auto& p = mesh.vertices[t[0]];
    const auto& q = mesh.vertices[t[1]];
    const auto& r = mesh.vertices[t[2]];
    volume += (p.x * (q.y * r.z - q.z * r.y) - p.y * (q.x * r.z - q.z * r.x) + p.z * (q.x * r.y - q.y * r.x)) / 6;
  }
  std::sort(edges.begin(), edges.end());
  edges.erase(std::unique(edges.begin(), edges.end()), edges.end());
  std::vector<bool> used(n, false), is_root(n, false);
  for (const auto& t : mesh.triangles)
    for (auto v : t) used[v] = true, is_root[find(v)] = true;
  const auto count = [](const std::vector<bool>& flags) {
    return static_cast<long>(std::count(flags.begin(), flags.end(), true));
  };
  const long euler = count(used) - static_cast<long>(edges.size()) + static_cast<long>(mesh.triangles.size());
  const long c = count(is_root);
  const auto box = part.bounding_box();
  return {{"source", part.report().source},
          {"repaired", part.report().repaired},
          {"closed", part.closed()},
          {"vertices", count(used)},
          {"triangles", mesh.triangles.size()},
          {"components", c},
          {"euler", euler},
          {"genus", part.closed() && (2 * c - euler) % 2 == 0 ? (2 * c - euler) / 2 : -1},
          {"volume", volume},
          {"bbox_min", {box.min.x, box.min.y, box.min.z}},
          {"bbox_max", {box.max.x, box.max.y, box.max.z}},
          {"extent", std::max({box.max.x - box.min.x, box.max.y - box.min.y, box.max.z - box.min.z})}};
}

int fail(const std::string& message) {
  std::fprintf(stderr, "lamina-meshcheck: %s\n", message.c_str());
  return k_exit_bad_input;
}

}  // namespace

int main(int argc, char** argv) {
  for (int i = 1; i < argc; ++i) {
    const std::string_view arg = argv[i];
    if (arg == "--help" || arg == "-h") {
      std::fputs(k_usage, stdout);
      return 0;
    }
  }
  Options options;
  try {
    options = parse(argc, argv);
  } catch (const UsageError& e) {
    return fail(e.what());
  } catch (const sim::OptionError& e) {
    return fail(e.what());
  }

  std::shared_ptr<const sim::Part> part;
  try {
    sim::PartOptions po;
    po.scale = options.scale;
    po.place = options.place;
    part = sim::Part::load(options.object, po);
  } catch (const std::exception& e) {
    return fail("--object " + options.object + ": " + e.what());
  }
  const rc::TriangleMesh truth = to_reconstruct(part->mesh());
  if (options.describe) {
    std::printf("%s\n", describe(*part, truth).dump().c_str());
    return 0;
  }

  rc::TriangleMesh mesh;
  try {
    mesh = rc::read_mesh_file(options.mesh);
  } catch (const std::exception& e) {
    return fail(e.what());
  }
  if (mesh.triangles.empty()) return fail(options.mesh + ": the mesh has no triangles");

  nlohmann::json out = invariants(rc::check_mesh(mesh));
  out["mesh"] = options.mesh;
  try {
    out["hausdorff_mm"] = rc::hausdorff_distance(mesh, truth, options.precision_mm);
  } catch (const std::exception& e) {
    return fail(options.mesh + ": Hausdorff distance: " + e.what());
  }
  out["precision_mm"] = options.precision_mm;
  out["object"] = describe(*part, truth);
  std::printf("%s\n", out.dump().c_str());
  return 0;
}
