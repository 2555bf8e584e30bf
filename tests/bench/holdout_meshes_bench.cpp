// CGAL meshes outside the development set (issue 20): every mesh of
// libcgal-demo's data/meshes that is a valid solid (closed, manifold,
// outward, free of self-intersections, at least 1,000 triangles), neither a
// development mesh nor a variant of one (the same proportions and genus:
// refined_elephant, rotor) nor an exact copy of another (pinion_small),
// scaled to 100 mm, sliced exactly at 60 and 120 generic levels and
// reconstructed. The figures are counters, one row per mesh and level
// count; the last lines count the meshes with the right topology (genus and
// components those of the original). No threshold is tuned to these meshes:
// they are measured, not fitted.
//   ./build/release/tests/bench/bench_holdout_meshes [--benchmark_filter=dino]
//
// Each row also writes the skin as a binary PLY, reads it back (float32 as
// the file holds it) and counts its self-intersections with the full pairwise
// test: `ply_self_x`; and check_skin's count (the slabs', no second test):
// `skin_self_x`.
//
// --join-reach=SPACINGS sets SkinOptions::join_reach_spacings (0: no joins),
// to see what the joins of thin tilted features change on these meshes.

#include <algorithm>
#include <array>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <tuple>
#include <vector>

#include <benchmark/benchmark.h>

#include "tests/reconstruct/dev_meshes.hpp"

namespace {

namespace rc = lamina::reconstruct;

struct Holdout {
  std::string name;
  long genus;
  std::size_t components;
};

std::array<double, 3> proportions(const rc::TriangleMesh& mesh) {
  rc::Point3 lo = mesh.vertices.front(), hi = lo;
  for (const auto& v : mesh.vertices) {
    lo = {std::min(lo.x, v.x), std::min(lo.y, v.y), std::min(lo.z, v.z)};
    hi = {std::max(hi.x, v.x), std::max(hi.y, v.y), std::max(hi.z, v.z)};
  }
  return {hi.x - lo.x, hi.y - lo.y, hi.z - lo.z};  // the mesh is scaled to 100 mm: these are its proportions
}

bool close(const std::array<double, 3>& a, const std::array<double, 3>& b) {
  for (int k = 0; k < 3; ++k)
    if (std::abs(a[k] - b[k]) > 1.0) return false;  // 1 % of 100 mm
  return true;
}

std::vector<Holdout> holdout_meshes() {
  std::vector<std::pair<std::array<double, 3>, long>> dev;
  for (const auto& m : rc::proof::k_dev_meshes) dev.push_back({proportions(rc::proof::load_dev_mesh(m.name)), m.genus});
  std::vector<std::string> names;
  for (const auto& entry : std::filesystem::directory_iterator(LAMINA_CGAL_MESHES))
    if (entry.path().extension() == ".off") names.push_back(entry.path().stem().string());
  std::sort(names.begin(), names.end());
  std::vector<Holdout> out;
  std::vector<std::tuple<std::size_t, std::size_t, std::array<double, 3>>> seen;  // vertices, triangles, proportions
  for (const std::string& name : names) {
    if (std::any_of(std::begin(rc::proof::k_dev_meshes), std::end(rc::proof::k_dev_meshes),
                    [&](const auto& m) { return name == m.name; }))
      continue;
    rc::TriangleMesh mesh;
    try {
      mesh = rc::proof::load_dev_mesh(name);
    } catch (const std::exception&) {
      continue;
    }
    if (mesh.triangles.size() < 1000) continue;
    const rc::MeshCheck c = rc::check_mesh(mesh);
    if (!c.closed || !c.manifold || !c.outward || c.self_intersections > 0 || c.degenerate_triangles > 0) continue;
    const auto p = proportions(mesh);
    if (std::any_of(dev.begin(), dev.end(), [&](const auto& d) { return d.second == c.genus && close(d.first, p); })) continue;
    if (std::any_of(seen.begin(), seen.end(), [&](const auto& s) {
          return std::get<0>(s) == mesh.vertices.size() && std::get<1>(s) == mesh.triangles.size() && close(std::get<2>(s), p);
        }))
      continue;
    seen.emplace_back(mesh.vertices.size(), mesh.triangles.size(), p);
    out.push_back({name, c.genus, c.components});
  }
  return out;
}

rc::SkinOptions& skin_options() {
  static rc::SkinOptions options;
  return options;
}

struct Row {
  bool right = false, valid = false;
};
std::map<std::size_t, std::map<std::string, Row>>& rows() {
  static std::map<std::size_t, std::map<std::string, Row>> r;
  return r;
}

void holdout(benchmark::State& state, Holdout mesh, std::size_t levels) {
  const rc::TriangleMesh original = rc::proof::load_dev_mesh(mesh.name);
  const rc::Slices slices = rc::slice_mesh(original, rc::generic_levels(original, levels));
  std::size_t points = 0, contours = 0;
  for (const auto& level : slices.contours.levels) {
    contours += level.contours.size();
    for (const auto& contour : level.contours) points += contour.points.size();
  }
  std::optional<rc::Result<rc::Reconstruction>> reconstructed;
  for (auto _ : state) {
    reconstructed.emplace(rc::reconstruct(slices.contours, skin_options()));
    benchmark::DoNotOptimize(*reconstructed);
  }
  const rc::Result<rc::Reconstruction>& result = *reconstructed;
  if (!result) {
    state.SkipWithError(("reconstruct failed: " + result.error().message).c_str());
    return;
  }
  const rc::TriangleMesh& skin = result.value().mesh;
  const rc::MeshCheck c = rc::check_mesh(skin);
  const rc::MeshCheck fast = rc::check_skin(skin, result.value().report);
  const auto path = std::filesystem::temp_directory_path() / ("lamina_holdout_" + mesh.name + ".ply");
  rc::write_mesh_file(skin, path);
  const rc::MeshCheck ply = rc::check_mesh(rc::read_mesh_file(path));
  std::filesystem::remove(path);
  std::size_t joins = 0, misses = 0;
  for (const auto& slab : result.value().report.slabs) {
    for (const auto& t : slab.transitions) joins += t.joined;
    for (const auto& w : slab.warnings) misses += w.message.find("not joined") != std::string::npos;
  }
  Row& row = rows()[levels][mesh.name];
  row.right = c.genus == mesh.genus && c.components == mesh.components;
  row.valid = c.closed && c.manifold && c.outward && c.self_intersections == 0;
  state.counters["right"] = row.right;
  state.counters["genus"] = static_cast<double>(c.genus);
  state.counters["genus_true"] = static_cast<double>(mesh.genus);
  state.counters["parts"] = static_cast<double>(c.components);
  state.counters["parts_true"] = static_cast<double>(mesh.components);
  state.counters["closed"] = c.closed;
  state.counters["manifold"] = c.manifold;
  state.counters["outward"] = c.outward;
  state.counters["self_x"] = static_cast<double>(c.self_intersections);
  state.counters["skin_self_x"] = static_cast<double>(fast.self_intersections);
  state.counters["ply_self_x"] = static_cast<double>(ply.self_intersections);
  state.counters["joins"] = static_cast<double>(joins);
  state.counters["not_joined"] = static_cast<double>(misses);
  state.counters["points"] = static_cast<double>(points);
  state.counters["contours"] = static_cast<double>(contours);
}

}  // namespace

int main(int argc, char** argv) {
  const std::string_view reach_flag = "--join-reach=";
  for (int i = 1; i < argc; ++i) {
    const std::string_view arg = argv[i];
    if (!arg.starts_with(reach_flag)) continue;
    skin_options().join_reach_spacings = std::stod(std::string(arg.substr(reach_flag.size())));
    std::printf("join reach %g spacings\n", skin_options().join_reach_spacings);
    for (int j = i; j + 1 < argc; ++j) argv[j] = argv[j + 1];
    --argc, --i;
  }
  for (const Holdout& mesh : holdout_meshes())
    for (std::size_t levels : {60u, 120u})
      benchmark::RegisterBenchmark((mesh.name + "/" + std::to_string(levels)).c_str(), holdout, mesh, levels)
          ->Unit(benchmark::kMillisecond)
          ->Iterations(1);
  benchmark::Initialize(&argc, argv);
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  for (const auto& [levels, meshes] : rows()) {
    std::size_t right = 0, valid = 0;
    std::string wrong;
    for (const auto& [name, row] : meshes) {
      right += row.right, valid += row.valid;
      if (!row.right) wrong += " " + name;
    }
    std::printf("%zu levels: right topology %zu of %zu, closed manifold outward without self-intersection %zu of %zu; wrong:%s\n",
                levels, right, meshes.size(), valid, meshes.size(), wrong.c_str());
  }
  return 0;
}
