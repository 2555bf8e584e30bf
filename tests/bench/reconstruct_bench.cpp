// The cost of growing the skin by one level (issue 3 targets: median at most
// 1 ms for a level of 1,000 points; adding level 1,000 at most 1.3 times
// adding level 10).
//   ./build/<dir>/tests/bench/bench_reconstruct --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
#include <cmath>
#include <memory>
#include <numbers>
#include <vector>

#include <benchmark/benchmark.h>

#include "reconstruct/skin.hpp"

namespace {

using lamina::reconstruct::Point2;
using lamina::reconstruct::RawLevel;
using lamina::reconstruct::Skin;

/// A wobbly closed section of a vase-like part: radius and phase change with z.
RawLevel level_at(double z, int points) {
  RawLevel level;
  level.z = z;
  level.contours.emplace_back();
  const double radius = 25 + 3 * std::sin(0.2 * z);
  for (int i = 0; i < points; ++i) {
    const double a = 2 * std::numbers::pi * i / points;
    const double r = radius * (1 + 0.05 * std::sin(5 * a + 0.3 * z));
    level.contours.back().points.push_back({150 + r * std::cos(a), 150 + r * std::sin(a)});
  }
  return level;
}

// Adds one level on top of a skin of 10 levels; the skin is rebuilt (off
// the clock) every 100 additions so that it stays small.
void BM_AddLevel(benchmark::State& state) {
  const int points = static_cast<int>(state.range(0));
  std::vector<RawLevel> levels;
  for (int k = 0; k < 110; ++k) levels.push_back(level_at(k * 0.5, points));
  auto fresh = [&] {
    auto skin = std::make_unique<Skin>();
    for (int k = 0; k < 10; ++k) (void)skin->add_level(levels[static_cast<std::size_t>(k)]);
    return skin;
  };
  auto skin = fresh();
  std::size_t next = 10;
  for (auto _ : state) {
    if (next == levels.size()) {
      state.PauseTiming();
      skin = fresh();
      next = 10;
      state.ResumeTiming();
    }
    const auto status = skin->add_level(levels[next++]);
    benchmark::DoNotOptimize(status);
  }
  state.SetItemsProcessed(state.iterations() * points);
}
BENCHMARK(BM_AddLevel)->Arg(100)->Arg(1000)->Arg(10000)->Unit(benchmark::kMillisecond);

// Adds one level of 1,000 points on top of a skin of `levels` levels: the
// cost must not depend on how many levels are already there.
void BM_AddLevelToSkinOf(benchmark::State& state) {
  const int existing = static_cast<int>(state.range(0));
  const int points = 1000;
  Skin skin;
  for (int k = 0; k < existing; ++k) (void)skin.add_level(level_at(k * 0.5, points));
  std::vector<RawLevel> more;
  for (int k = 0; k < 64; ++k) more.push_back(level_at((existing + k) * 0.5, points));
  std::size_t next = 0;
  for (auto _ : state) {
    const auto status = skin.add_level(more[next++]);
    benchmark::DoNotOptimize(status);
  }
}
// A fixed iteration count keeps the skin at about `levels` levels.
BENCHMARK(BM_AddLevelToSkinOf)->Arg(10)->Arg(1000)->Iterations(64)->Unit(benchmark::kMillisecond);

// Assembling the whole mesh is the separate O(total) call.
void BM_AssembleMesh(benchmark::State& state) {
  Skin skin;
  for (int k = 0; k < static_cast<int>(state.range(0)); ++k) (void)skin.add_level(level_at(k * 0.5, 1000));
  for (auto _ : state) benchmark::DoNotOptimize(skin.mesh());
}
BENCHMARK(BM_AssembleMesh)->Arg(100)->Unit(benchmark::kMillisecond);

}  // namespace
