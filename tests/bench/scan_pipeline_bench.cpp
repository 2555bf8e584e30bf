// The daemon's per-level pipeline, run the way ScanSession runs it when a
// level completes (issue 6):
//
//   hits ─► Journal (one append per hit, LevelEnd) ─► make_level_assembler
//   (assembly + stylus compensation) ─► Skin::add_level ─► ScanRecord::level_done
//   (contours, mesh revision, level_done / slab / mesh events into the EventHub)
//   ─► Journal::settle (the level end's fsync, owed until the mesh is out)
//
// BM_LevelToMeshRevision/<levels already in the skin>: latency from a level's
// last hit to its mesh revision (target: at most 5 ms for a 1,000-point level),
// early in a scan and after 500 levels, so it shows whether the cost grows with
// the skin. The time is wall time of that window (manual time); counters split
// it by phase (ms) and add the thread's CPU time (the machine is shared: wall
// time includes waiting for the CPU), `level_end_fsync_ms` is the fsync that
// follows the window (before the stylus moves on, as in ScanSession), and
// `first_get_ply_ms` is what the first watcher's GET /api/v1/mesh?format=ply
// then costs.
//   ./build/release/tests/bench/bench_scan_pipeline --benchmark_filter=LevelToMeshRevision
//
// BM_ScanPeakMemory: 1,000 levels of 1,000 hits through the same pipeline,
// with a watcher fetching the PLY every 100 levels and at the end, holding
// what the session holds (each level's hit positions, as ScanSession::Run::done does).
// Prints the process's peak RSS (target: at most 200 MB); run it alone, peak
// RSS is per process:
//   ./build/release/tests/bench/bench_scan_pipeline --benchmark_filter=ScanPeakMemory
//
// The journal lives in $LAMINA_BENCH_DIR (default: the system temp folder).

#include <benchmark/benchmark.h>

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <numbers>
#include <string>
#include <vector>

#include <time.h>
#include <unistd.h>

#include "daemon/config.hpp"
#include "daemon/journal.hpp"
#include "daemon/scan_parts.hpp"
#include "daemon/scan_record.hpp"
#include "protocol/event_hub.hpp"
#include "reconstruct/skin.hpp"

namespace {

using namespace lamina::daemon;
namespace protocol = lamina::protocol;
namespace reconstruct = lamina::reconstruct;
using Clock = std::chrono::steady_clock;

constexpr int k_points = 1000;

/// The hits of a contour-follow walk round a wobbling cylinder (so every
/// slab is a 1:1 tube whose contours change), ball centres 1 mm out.
std::vector<journal::Hit> level_hits(std::uint32_t level, double z) {
  std::vector<journal::Hit> hits;
  hits.reserve(k_points);
  const double radius = (k_points * 2.0 / (2 * std::numbers::pi)) * (1 + 0.05 * std::sin(z / 7));  // ~2 mm apart
  for (std::uint32_t i = 0; i < k_points; ++i) {
    const double a = 2 * std::numbers::pi * i / k_points;
    const double ball = radius + 1.0;
    hits.push_back({level, i, {400 + ball * std::cos(a), 400 + ball * std::sin(a), z}, {-std::cos(a), -std::sin(a), 0}});
  }
  return hits;
}

std::filesystem::path bench_dir() {
  const char* dir = std::getenv("LAMINA_BENCH_DIR");
  return dir ? std::filesystem::path(dir) : std::filesystem::temp_directory_path();
}

double thread_cpu_s() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + static_cast<double>(ts.tv_nsec) * 1e-9;
}

double ms_since(Clock::time_point t) { return std::chrono::duration<double, std::milli>(Clock::now() - t).count(); }

/// A /proc/self/status field in MB (VmRSS, VmHWM).
double proc_status_mb(const std::string& field) {
  std::ifstream in("/proc/self/status");
  std::string key;
  while (in >> key) {
    if (key == field + ":") {
      double kb = 0;
      in >> kb;
      return kb / 1024;
    }
    std::getline(in, key);
  }
  return -1;
}

/// The parts ScanSession uses for one scan, wired as laminad wires them.
struct Pipeline {
  Config config;
  std::filesystem::path path;
  std::unique_ptr<Journal> journal;
  LevelAssembler assembler;
  std::shared_ptr<protocol::EventHub> hub = std::make_shared<protocol::EventHub>();
  std::shared_ptr<ScanRecord> record = std::make_shared<ScanRecord>(hub);
  reconstruct::Skin skin;
  std::map<double, std::vector<lamina::drivers::Vec3>> done;  ///< as ScanSession::Run::done keeps them: hit positions
  std::uint64_t hits = 0;
  std::uint32_t next_level = 0;
  std::string error;

  /// Phase times of the last level, ms.
  double end_ms = 0, assemble_ms = 0, add_ms = 0, publish_ms = 0, cpu_ms = 0, total_ms = 0;

  explicit Pipeline(const std::string& name) {
    config.scan.point_spacing = 2.0;
    config.probe.stylus_radius = 1.0;
    assembler = make_level_assembler(config);
    path = bench_dir() / ("lamina_bench_" + name + "_" + std::to_string(::getpid()) + ".journal");
    std::filesystem::remove(path);
    auto created = Journal::create(path, nullptr);
    if (!created) {
      error = created.error().message;
      return;
    }
    journal = std::move(*created);
    record->begin_scan("bench", 0, protocol::ScanPlan{});
  }
  ~Pipeline() {
    journal.reset();
    std::filesystem::remove(path);
  }

  /// One level, as ScanSession::scan_level and add_to_skin do it; the
  /// latency window runs from the moment the last hit is in the journal.
  bool level() {
    const std::uint32_t id = next_level++;
    const double z = 1.0 + id;
    auto level = level_hits(id, z);
    record->level_started(z);
    if (!journal->append(journal::LevelStart{id, z})) return fail("journal LevelStart");
    for (const auto& hit : level) {
      if (!journal->append(hit)) return fail("journal Hit");
      record->set_hits(++hits);
    }
    const auto start = Clock::now();
    const double cpu_start = thread_cpu_s();
    if (!journal->append_sync_owed(journal::LevelEnd{id, static_cast<std::uint32_t>(level.size())}))
      return fail("journal LevelEnd");
    auto t = Clock::now();
    auto raw = assembler(z, level, error);
    if (!raw) return false;
    assemble_ms = ms_since(t);
    t = Clock::now();
    if (auto status = skin.add_level(*raw); !status) return fail(status.error->message);
    add_ms = ms_since(t);
    t = Clock::now();
    auto& positions = done[z];
    positions.reserve(level.size());
    for (const auto& hit : level) positions.push_back(hit.position);
    record->level_done(*raw, skin, false, level.size());
    publish_ms = ms_since(t);
    total_ms = ms_since(start);
    cpu_ms = (thread_cpu_s() - cpu_start) * 1e3;
    t = Clock::now();
    if (!journal->sync_owed()) return fail("the level end owes no fsync");
    if (!journal->settle()) return fail("journal fsync");
    end_ms = ms_since(t);
    return true;
  }

  bool fail(const std::string& what) {
    error = what;
    return false;
  }
};

void BM_LevelToMeshRevision(benchmark::State& state) {
  Pipeline pipeline("latency");
  if (!pipeline.error.empty()) return state.SkipWithError(pipeline.error.c_str());
  for (std::int64_t i = 0; i < state.range(0); ++i)
    if (!pipeline.level()) return state.SkipWithError(pipeline.error.c_str());
  double end = 0, assemble = 0, add = 0, publish = 0, cpu = 0, get = 0;
  for (auto _ : state) {
    if (!pipeline.level()) return state.SkipWithError(pipeline.error.c_str());
    state.SetIterationTime(pipeline.total_ms / 1e3);
    end += pipeline.end_ms, assemble += pipeline.assemble_ms, add += pipeline.add_ms;
    publish += pipeline.publish_ms, cpu += pipeline.cpu_ms;
    const auto t = Clock::now();
    auto encoded = pipeline.record->encoded_mesh(protocol::MeshFormat::ply);
    if (!encoded) return state.SkipWithError(encoded.error().message.c_str());
    benchmark::DoNotOptimize(encoded);
    get += ms_since(t);
  }
  const auto n = static_cast<double>(state.iterations());
  state.counters["level_end_fsync_ms"] = end / n;
  state.counters["assemble_ms"] = assemble / n;
  state.counters["add_level_ms"] = add / n;
  state.counters["level_done_ms"] = publish / n;
  state.counters["window_cpu_ms"] = cpu / n;
  state.counters["first_get_ply_ms"] = get / n;
  state.counters["skin_levels"] = static_cast<double>(pipeline.skin.level_count());
  if (auto mesh = pipeline.record->mesh()) state.counters["mesh_triangles"] = static_cast<double>(mesh->triangles.size());
}
BENCHMARK(BM_LevelToMeshRevision)->Arg(1)->Arg(500)->Iterations(10)->UseManualTime()->Unit(benchmark::kMillisecond);

void BM_ScanPeakMemory(benchmark::State& state) {
  const double rss_before = proc_status_mb("VmRSS");
  std::size_t ply_bytes = 0;
  double last_level_ms = 0;
  for (auto _ : state) {
    Pipeline pipeline("memory");
    if (!pipeline.error.empty()) return state.SkipWithError(pipeline.error.c_str());
    for (std::int64_t i = 0; i < state.range(0); ++i) {
      if (!pipeline.level()) return state.SkipWithError(pipeline.error.c_str());
      if ((i + 1) % 100 == 0) {  // a watcher fetches the mesh
        auto encoded = pipeline.record->encoded_mesh(protocol::MeshFormat::ply);
        if (!encoded) return state.SkipWithError(encoded.error().message.c_str());
        ply_bytes = encoded.value().bytes->size();
      }
    }
    last_level_ms = pipeline.total_ms;
    state.counters["rss_at_end_mb"] = proc_status_mb("VmRSS");
    if (auto mesh = pipeline.record->mesh()) state.counters["mesh_triangles"] = static_cast<double>(mesh->triangles.size());
  }
  state.counters["levels"] = static_cast<double>(state.range(0));
  state.counters["rss_before_mb"] = rss_before;
  state.counters["peak_rss_mb"] = proc_status_mb("VmHWM");
  state.counters["ply_mb"] = static_cast<double>(ply_bytes) / (1024.0 * 1024.0);
  state.counters["last_level_ms"] = last_level_ms;
}
BENCHMARK(BM_ScanPeakMemory)->Arg(1000)->Iterations(1)->Unit(benchmark::kSecond);

}  // namespace
