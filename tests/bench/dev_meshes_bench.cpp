// The full table of the proof on real meshes (issue 3): each development mesh
// (scaled to 100 mm) sliced at 30, 60 and 120 generic levels, reconstructed,
// and measured. The timed loop is reconstruct() from the slices; the figures
// (closed, manifold, self-intersections, genus, components, Hausdorff) are
// counters measured once per row.
//   ./build/<dir>/tests/bench/bench_dev_meshes [--benchmark_filter=elephant]

#include <map>
#include <string>

#include <benchmark/benchmark.h>

#include "tests/reconstruct/dev_meshes.hpp"

namespace {

namespace rc = lamina::reconstruct;

void dev_mesh(benchmark::State& state, rc::proof::DevMesh known, std::size_t levels) {
  const rc::TriangleMesh original = rc::proof::load_dev_mesh(known.name);
  const rc::proof::Figures f = rc::proof::prove(original, levels);
  if (!f.reconstructed) {
    state.SkipWithError(("reconstruct failed: " + f.error).c_str());
    return;
  }
  const rc::Slices slices = rc::slice_mesh(original, rc::generic_levels(original, levels));
  for (auto _ : state) {
    auto result = rc::reconstruct(slices.contours);
    benchmark::DoNotOptimize(result);
  }
  const rc::MeshCheck& c = f.check;
  state.counters["closed"] = c.closed;
  state.counters["manifold"] = c.manifold;
  state.counters["outward"] = c.outward;
  state.counters["self_x"] = static_cast<double>(c.self_intersections);
  state.counters["genus"] = static_cast<double>(c.genus);
  state.counters["genus_true"] = static_cast<double>(known.genus);
  state.counters["parts"] = static_cast<double>(c.components);
  state.counters["ambiguous"] = static_cast<double>(f.ambiguous_slabs);
  state.counters["H_mm"] = f.hausdorff_mm;
  state.counters["H_per_h"] = f.hausdorff_mm / f.spacing_mm;  // target: at most 1
  // No surface over the levels' material comes closer (a feature between levels that no contour sees).
  state.counters["unseen_per_h"] = f.unseen_mm / f.spacing_mm;
  state.counters["triangles"] = static_cast<double>(c.triangles);
  state.counters["points"] = static_cast<double>(f.points);
}

const bool registered = [] {
  for (const auto& mesh : rc::proof::k_dev_meshes)
    for (std::size_t levels : {30u, 60u, 120u})
      benchmark::RegisterBenchmark((std::string(mesh.name) + "/" + std::to_string(levels)).c_str(), dev_mesh, mesh,
                                   levels)
          ->Unit(benchmark::kMillisecond);
  return true;
}();

}  // namespace
