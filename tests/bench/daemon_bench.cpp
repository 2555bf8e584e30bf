// Hits per second through the journal and level assembly (issue 6 target:
// at least 500,000 per second, fsync per level). Each iteration journals one
// level of `points` hits (LevelStart, the hits, LevelEnd with its fsync) and
// assembles it into contours, as the scan session does.
//   ./build/release/tests/bench/bench_daemon --benchmark_filter=Journal
// The journal lives in $LAMINA_BENCH_DIR (default: the system temp folder):
// point it at the disk the daemon's state_dir uses, fsync cost depends on it.

#include <benchmark/benchmark.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <numbers>
#include <random>
#include <span>
#include <vector>

#include <unistd.h>

#include "daemon/journal.hpp"
#include "daemon/level_assembly.hpp"
#include "daemon/stylus_compensation.hpp"

namespace {

using namespace lamina::daemon;

std::vector<LevelHit> circle_hits(int points, double z) {
  std::vector<LevelHit> hits;
  const double radius = points * 2.0 / (2 * std::numbers::pi);  // 2 mm apart
  for (int i = 0; i < points; ++i) {
    const double a = 2 * std::numbers::pi * i / points;
    hits.push_back({{150 + radius * std::cos(a), 150 + radius * std::sin(a), z}, {-std::cos(a), -std::sin(a), 0}});
  }
  return hits;
}

std::filesystem::path bench_dir() {
  const char* dir = std::getenv("LAMINA_BENCH_DIR");
  return dir ? std::filesystem::path(dir) : std::filesystem::temp_directory_path();
}

void run(benchmark::State& state, bool ordered, bool batched = false) {
  const int points = static_cast<int>(state.range(0));
  auto hits = circle_hits(points, 10);
  if (!ordered) std::shuffle(hits.begin(), hits.end(), std::mt19937(1));
  const auto path = bench_dir() / ("lamina_bench_" + std::to_string(::getpid()) + ".journal");
  std::filesystem::remove(path);
  auto journal = Journal::create(path, nullptr);
  if (!journal) {
    state.SkipWithError(journal.error().message.c_str());
    return;
  }
  AssemblyOptions options;
  options.point_spacing = 2;
  options.ordered = ordered;
  std::uint32_t level = 0;
  std::size_t contours = 0;
  std::vector<journal::Record> burst;
  for (auto _ : state) {
    (void)(*journal)->append(journal::LevelStart{level, 10});
    if (batched) {
      // Hits written in bursts of 100 (an arm's second of samples), one append each.
      for (std::uint32_t i = 0; i < hits.size(); i += 100) {
        burst.clear();
        for (std::uint32_t k = i; k < std::min<std::size_t>(i + 100, hits.size()); ++k)
          burst.push_back(journal::Hit{level, k, hits[k].position, hits[k].direction});
        (void)(*journal)->append(std::span<const journal::Record>(burst));
      }
    } else {
      for (std::uint32_t i = 0; i < hits.size(); ++i)
        (void)(*journal)->append(journal::Hit{level, i, hits[i].position, hits[i].direction});
    }
    (void)(*journal)->append(journal::LevelEnd{level, static_cast<std::uint32_t>(hits.size())});
    const auto assembled = assemble_level(hits, 10, PlaneFrame{}, options);
    const auto raw = compensate_stylus(assembled, 1.0);
    contours += raw.contours.size();
    benchmark::DoNotOptimize(raw);
    ++level;
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations()) * points);
  state.counters["fsyncs_per_level"] =
      benchmark::Counter(static_cast<double>((*journal)->syncs()) / static_cast<double>(std::max<std::uint32_t>(level, 1)));
  state.counters["contours_per_level"] = static_cast<double>(contours) / std::max<std::uint32_t>(level, 1);
  journal->reset();
  std::filesystem::remove(path);
}

void BM_JournalAndAssembleOrderedLevel(benchmark::State& state) { run(state, true); }
void BM_JournalAndAssembleUnorderedLevel(benchmark::State& state) { run(state, false); }
void BM_JournalBurstsAndAssembleUnorderedLevel(benchmark::State& state) { run(state, false, true); }
BENCHMARK(BM_JournalAndAssembleOrderedLevel)->Arg(1000)->Arg(10000)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_JournalAndAssembleUnorderedLevel)->Arg(1000)->Arg(10000)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_JournalBurstsAndAssembleUnorderedLevel)->Arg(1000)->Unit(benchmark::kMicrosecond);

// The journal alone: framing + CRC + the copy into the mapped file per hit, no fsync.
void BM_JournalAppendHit(benchmark::State& state) {
  const auto path = bench_dir() / ("lamina_bench_hit_" + std::to_string(::getpid()) + ".journal");
  std::filesystem::remove(path);
  auto journal = Journal::create(path, nullptr, FlushPolicy([] { return std::chrono::steady_clock::time_point{}; }));
  if (!journal) {
    state.SkipWithError(journal.error().message.c_str());
    return;
  }
  std::uint32_t i = 0;
  for (auto _ : state) (void)(*journal)->append(journal::Hit{0, i++, {1, 2, 3}, {0, 0, 1}});
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations()));
  journal->reset();
  std::filesystem::remove(path);
}
BENCHMARK(BM_JournalAppendHit);

// Level assembly alone.
void BM_AssembleLevel(benchmark::State& state) {
  auto hits = circle_hits(static_cast<int>(state.range(0)), 10);
  std::shuffle(hits.begin(), hits.end(), std::mt19937(1));
  AssemblyOptions options;
  options.point_spacing = 2;
  for (auto _ : state) benchmark::DoNotOptimize(assemble_level(hits, 10, PlaneFrame{}, options));
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations()) * state.range(0));
}
BENCHMARK(BM_AssembleLevel)->Arg(1000)->Unit(benchmark::kMicrosecond);

}  // namespace
