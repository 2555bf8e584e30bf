// The elephant at 60 levels from its contour file, whole run: read and parse
// the file, reconstruct, encode the PLY (issue 3 target: at most 30 ms).
// And the whole run of lamina-reconstruct (issue 20: read, build, check,
// write) on every development mesh whose sections at 60 or 120 generic
// levels hold 10k to 70k points: tests/tools/vtk_compare.py runs VTK's
// filter on the same contour files, beside lamina-reconstruct itself.
//   ./build/<dir>/tests/bench/bench_reconstruct_file

#include <cstdint>
#include <filesystem>
#include <string>

#include <benchmark/benchmark.h>

#include "reconstruct/contour_file.hpp"
#include "reconstruct/mesh_io.hpp"
#include "tests/reconstruct/dev_meshes.hpp"

namespace {

namespace rc = lamina::reconstruct;

void elephant_from_file(benchmark::State& state) {
  const auto levels = static_cast<std::size_t>(state.range(0));
  const rc::TriangleMesh elephant = rc::proof::load_dev_mesh("elephant");
  const rc::Slices slices = rc::slice_mesh(elephant, rc::generic_levels(elephant, levels));
  const auto path = std::filesystem::temp_directory_path() / ("lamina_bench_elephant_" + std::to_string(levels) + ".contours");
  rc::write_contour_file(slices.contours, path);
  std::size_t triangles = 0, bytes = 0;
  for (auto _ : state) {
    const rc::ContourSet contours = rc::read_contour_file(path);
    auto result = rc::reconstruct(contours);
    if (!result) {
      state.SkipWithError(result.error().message.c_str());
      break;
    }
    const std::string ply = rc::encode_mesh(result.value().mesh, rc::MeshFormat::ply);
    triangles = result.value().mesh.triangles.size();
    bytes = ply.size();
    benchmark::DoNotOptimize(bytes);
  }
  state.counters["triangles"] = static_cast<double>(triangles);
  state.counters["ply_bytes"] = static_cast<double>(bytes);
  state.counters["file_bytes"] = static_cast<double>(std::filesystem::file_size(path));
  std::filesystem::remove(path);
}
BENCHMARK(elephant_from_file)->Arg(60)->Arg(120)->Unit(benchmark::kMillisecond);

// The I/O share of the whole run: parsing the contour file alone, and
// encoding the reconstructed mesh alone.
void elephant_read_contours(benchmark::State& state) {
  const rc::TriangleMesh elephant = rc::proof::load_dev_mesh("elephant");
  const rc::Slices slices = rc::slice_mesh(elephant, rc::generic_levels(elephant, static_cast<std::size_t>(state.range(0))));
  const std::string text = rc::encode_contour_file(slices.contours);
  for (auto _ : state) {
    auto contours = rc::parse_contour_file(text);
    benchmark::DoNotOptimize(contours);
  }
  state.SetBytesProcessed(static_cast<std::int64_t>(state.iterations() * text.size()));
}
BENCHMARK(elephant_read_contours)->Arg(60)->Unit(benchmark::kMillisecond);

void elephant_encode_mesh(benchmark::State& state) {
  const rc::TriangleMesh elephant = rc::proof::load_dev_mesh("elephant");
  const auto format = static_cast<rc::MeshFormat>(state.range(0));
  for (auto _ : state) {
    auto bytes = rc::encode_mesh(elephant, format);
    benchmark::DoNotOptimize(bytes);
  }
  state.SetLabel(std::string(rc::to_string(format)) + ", " + std::to_string(elephant.triangles.size()) + " triangles");
}
BENCHMARK(elephant_encode_mesh)->DenseRange(0, 3)->Unit(benchmark::kMillisecond);

// What lamina-reconstruct does with a contour file, in one process: read,
// reconstruct, check (check_skin: the slabs' own counts), write the PLY.
void whole_run(benchmark::State& state, std::string name, std::size_t levels) {
  const rc::TriangleMesh mesh = rc::proof::load_dev_mesh(name);
  const rc::Slices slices = rc::slice_mesh(mesh, rc::generic_levels(mesh, levels));
  const auto dir = std::filesystem::temp_directory_path();
  const auto path = dir / ("lamina_bench_" + name + "_" + std::to_string(levels) + ".contours");
  const auto out = dir / ("lamina_bench_" + name + "_" + std::to_string(levels) + ".ply");
  rc::write_contour_file(slices.contours, path);
  std::size_t points = 0;
  for (const auto& level : slices.contours.levels)
    for (const auto& contour : level.contours) points += contour.points.size();
  rc::MeshCheck check;
  for (auto _ : state) {
    const rc::ContourSet contours = rc::read_contour_file(path);
    auto result = rc::reconstruct(contours);
    if (!result) {
      state.SkipWithError(result.error().message.c_str());
      break;
    }
    check = rc::check_skin(result.value().mesh, result.value().report);
    rc::write_mesh_file(result.value().mesh, out);
  }
  state.counters["points"] = static_cast<double>(points);
  state.counters["triangles"] = static_cast<double>(check.triangles);
  state.counters["genus"] = static_cast<double>(check.genus);
  state.counters["parts"] = static_cast<double>(check.components);
  state.counters["self_x"] = static_cast<double>(check.self_intersections);
  std::filesystem::remove(path);
  std::filesystem::remove(out);
}

const bool registered = [] {
  for (const auto& mesh : rc::proof::k_dev_meshes)
    for (std::size_t levels : {60u, 120u}) {
      const rc::TriangleMesh m = rc::proof::load_dev_mesh(mesh.name);
      std::size_t points = 0;
      for (const auto& level : rc::slice_mesh(m, rc::generic_levels(m, levels)).contours.levels)
        for (const auto& contour : level.contours) points += contour.points.size();
      if (points < 10000 || points > 70000) continue;
      benchmark::RegisterBenchmark(("whole_run/" + std::string(mesh.name) + "/" + std::to_string(levels)).c_str(), whole_run,
                                   std::string(mesh.name), levels)
          ->Unit(benchmark::kMillisecond);
    }
  return true;
}();

}  // namespace
