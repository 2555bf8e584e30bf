// The inspection's cost (issue 21): one level of 1,000 hits against a nominal
// of about 100,000 triangles, as the daemon pays it while a scan runs
// (target: under 5 ms), with and without best-fit; the whole inspection as
// GET /api/v1/inspection computes it; and the offline best fit.
//
//   build/release/tests/bench/bench_inspect
#include <benchmark/benchmark.h>

#include <cmath>
#include <map>
#include <memory>
#include <random>

#include "reconstruct/inspector.hpp"
#include "tests/reconstruct/inspection_parts.hpp"

namespace {

namespace rc = lamina::reconstruct;
namespace test = lamina::reconstruct::test;

/// A drafted block meshed finely enough for over 100,000 triangles.
const rc::TriangleMesh& part() {
  static const rc::TriangleMesh mesh = test::make_drafted_block(7, 50, 30, 0.285);
  return mesh;
}

std::shared_ptr<const rc::Nominal> nominal() {
  static const auto n = std::make_shared<const rc::Nominal>(part());
  return n;
}

/// Levels of about `hits` hits each over the part, moved 0.5 mm and 0.2 degrees
/// off the nominal, with 2 um of probe noise.
const std::vector<rc::InspectionLevel>& levels(std::size_t hits) {
  static std::map<std::size_t, std::vector<rc::InspectionLevel>> cache;
  auto& out = cache[hits];
  if (!out.empty()) return out;
  std::mt19937 random(3);
  const auto motion = test::random_motion(random, {0, 0, 15}, 0.5, 0.2);
  const auto moved = test::transformed(part(), motion);
  // A point spacing that gives at least `hits` on every level (the walls
  // lean in, so the top level is the shortest), then each level cut to `hits`.
  auto probe = test::scan_levels(moved, 28.9, 29, 1, 1.0, 0, random);
  const double perimeter = static_cast<double>(probe.front().points.size());
  auto all = test::scan_levels(moved, 1, 29, 0.5, 0.98 * perimeter / static_cast<double>(hits), 0.002, random);
  for (auto& level : all)
    if (level.points.size() > hits) level.points.resize(hits);
  out = std::move(all);
  return out;
}

void level_cost(benchmark::State& state, rc::Alignment alignment) {
  const auto& all = levels(1000);
  rc::InspectorOptions options;
  options.alignment = alignment;
  rc::Inspector inspector(nominal(), options);
  std::size_t i = 0, points = 0;
  for (auto _ : state) {
    const auto& level = all[i % all.size()];
    // A new z each time: the inspector grows as a scan does.
    benchmark::DoNotOptimize(inspector.add_level(level.z + 1e-7 * static_cast<double>(i), level.points));
    points += level.points.size();
    ++i;
  }
  state.counters["hits_per_level"] = static_cast<double>(points) / static_cast<double>(i);
  state.counters["triangles"] = static_cast<double>(nominal()->mesh().triangles.size());
  state.counters["levels_at_end"] = static_cast<double>(inspector.levels());
}

void BM_InspectLevel_None(benchmark::State& state) { level_cost(state, rc::Alignment::none); }
void BM_InspectLevel_BestFit(benchmark::State& state) { level_cost(state, rc::Alignment::best_fit); }
BENCHMARK(BM_InspectLevel_None)->Unit(benchmark::kMillisecond)->MeasureProcessCPUTime();
BENCHMARK(BM_InspectLevel_BestFit)->Unit(benchmark::kMillisecond)->MeasureProcessCPUTime();

/// The whole inspection (GET /api/v1/inspection, report.json) after
/// state.range(0) levels of 1,000 hits, the alignment settled: deviations
/// recomputed for every level, and the coverage.
void BM_InspectionSnapshot(benchmark::State& state) {
  const auto& all = levels(1000);
  rc::InspectorOptions options;
  options.alignment = rc::Alignment::best_fit;
  options.drift_mm = -1;  // the worst case: every level computed again each time
  rc::Inspector inspector(nominal(), options);
  for (int i = 0; i < state.range(0); ++i) {
    const auto& level = all[static_cast<std::size_t>(i) % all.size()];
    inspector.add_level(level.z + 1e-7 * i, level.points);
  }
  inspector.settle();
  for (auto _ : state) benchmark::DoNotOptimize(inspector.inspection());
  state.counters["hits"] = static_cast<double>(state.range(0)) * 1000;
}
BENCHMARK(BM_InspectionSnapshot)->Arg(10)->Arg(100)->Unit(benchmark::kMillisecond)->MeasureProcessCPUTime()->Iterations(3);

/// The offline best fit (lamina-inspect --align best-fit) from the placement,
/// 56 levels of 1,000 hits.
void BM_BestFitOffline(benchmark::State& state) {
  const auto& all = levels(1000);
  std::vector<rc::ProbePoint> points;
  for (const auto& level : all) points.insert(points.end(), level.points.begin(), level.points.end());
  int iterations = 0;
  for (auto _ : state) {
    const auto fit = rc::best_fit(*nominal(), points, rc::RigidTransform{}, rc::FitStart::placement);
    iterations = fit.iterations;
    benchmark::DoNotOptimize(fit);
  }
  state.counters["points"] = static_cast<double>(points.size());
  state.counters["iterations"] = iterations;
}
BENCHMARK(BM_BestFitOffline)->Unit(benchmark::kMillisecond)->MeasureProcessCPUTime()->Iterations(3);

}  // namespace
