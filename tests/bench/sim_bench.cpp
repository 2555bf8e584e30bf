// Probe physics throughput (issue 4: at least 100,000 touches per second on
// bunny00, one core) and part set-up cost.
//   ./build/release/tests/bench/bench_sim
// Touches: a probe move of 10 mm (5 mm approach, 5 mm search) along the
// surface normal direction toward the part's centre, ball radius 1 mm, on
// bunny00 scaled to 100 mm; the start points are found once, outside the
// timing loop.

#include <benchmark/benchmark.h>

#include <cmath>
#include <numbers>
#include <random>
#include <vector>

#include "sim/machine.hpp"
#include "sim/part.hpp"

namespace {

using lamina::sim::Part;
using lamina::sim::PartOptions;
using lamina::sim::Vec3;

constexpr double k_radius = 1.0;

std::shared_ptr<const Part> bunny() {
  static const auto part = [] {
    const std::string path = std::string(LAMINA_CGAL_MESHES) + "/bunny00.off";
    const auto raw = Part::load(path);
    const auto box = raw->bounding_box();
    const double extent = std::max({box.max.x - box.min.x, box.max.y - box.min.y, box.max.z - box.min.z});
    return Part::load(path, PartOptions{100.0 / extent, Vec3{150, 150, 10}, false, nullptr});
  }();
  return part;
}

struct Probe {
  Vec3 from, to;
};

/// Probe moves 5 mm before to 5 mm beyond the surface, toward the centre,
/// from 4096 directions (those whose line actually meets the part).
const std::vector<Probe>& probes() {
  static const std::vector<Probe> list = [] {
    const auto part = bunny();
    const auto box = part->bounding_box();
    const Vec3 centre{(box.min.x + box.max.x) / 2, (box.min.y + box.max.y) / 2, (box.min.z + box.max.z) / 2};
    std::vector<Probe> out;
    const int n = 4096;
    const double golden = std::numbers::pi * (3 - std::sqrt(5.0));
    for (int i = 0; i < n; ++i) {
      const double z = 1 - 2 * (i + 0.5) / n, rho = std::sqrt(1 - z * z);
      const Vec3 d{rho * std::cos(golden * i), rho * std::sin(golden * i), z};
      const Vec3 far{centre.x + 120 * d.x, centre.y + 120 * d.y, centre.z + 120 * d.z};
      const auto contact = part->probe_tree().first_contact(far, centre, k_radius);
      if (!contact) continue;
      const Vec3 c = contact->centre;
      out.push_back({{c.x + 5 * d.x, c.y + 5 * d.y, c.z + 5 * d.z}, {c.x - 5 * d.x, c.y - 5 * d.y, c.z - 5 * d.z}});
    }
    return out;
  }();
  return list;
}

/// The physics alone: first contact of the swept ball.
void BM_SweptBallContactBunny(benchmark::State& state) {
  const auto part = bunny();
  const auto& list = probes();
  std::size_t i = 0, touched = 0;
  for (auto _ : state) {
    const Probe& p = list[i++ % list.size()];
    auto contact = part->probe_tree().first_contact(p.from, p.to, k_radius);
    touched += contact.has_value();
    benchmark::DoNotOptimize(contact);
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations()));
  state.counters["touches_per_s"] = benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
  state.counters["triangles"] = static_cast<double>(part->mesh().triangles.size());
  state.counters["touched_fraction"] = static_cast<double>(touched) / static_cast<double>(state.iterations());
}
BENCHMARK(BM_SweptBallContactBunny);

/// A probing cycle on the Machine: probe toward the part, then retract to the
/// start (the retract is a checked move too). Counts touches per second.
void BM_MachineProbeAndRetractBunny(benchmark::State& state) {
  lamina::sim::MachineOptions options;
  options.noise_sigma_mm = 0.002;
  lamina::sim::Machine machine(bunny(), options);
  (void)machine.home();
  const auto& list = probes();
  std::size_t i = 0;
  machine.set_position(list[0].from);
  for (auto _ : state) {
    const Probe& p = list[i % list.size()];
    auto hit = machine.probe(p.to, 300);
    auto back = machine.move(p.from, 3000);
    benchmark::DoNotOptimize(hit);
    benchmark::DoNotOptimize(back);
    // The next probe starts from its own start point, placed by hand (a
    // planner's clearance moves would bring it there); the probe then pays
    // the inside-material test of a new position: a conservative figure.
    machine.set_position(list[++i % list.size()].from);
  }
  state.counters["touches_per_s"] = benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_MachineProbeAndRetractBunny);

/// Machine::probe alone, after set_position: includes the inside-material
/// test (CGAL Side_of_triangle_mesh) a probe needs when the position is new.
void BM_MachineProbeAfterSetPositionBunny(benchmark::State& state) {
  lamina::sim::Machine machine(bunny(), lamina::sim::MachineOptions{});
  (void)machine.home();
  const auto& list = probes();
  std::size_t i = 0;
  for (auto _ : state) {
    const Probe& p = list[i++ % list.size()];
    machine.set_position(p.from);
    auto hit = machine.probe(p.to, 300);
    benchmark::DoNotOptimize(hit);
  }
  state.counters["touches_per_s"] = benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_MachineProbeAfterSetPositionBunny);

void BM_LoadPart(benchmark::State& state, const char* object) {
  for (auto _ : state) benchmark::DoNotOptimize(Part::load(object));
}
BENCHMARK_CAPTURE(BM_LoadPart, sphere25, "sphere:25")->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_LoadPart, torus30_10, "torus:30,10")->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_LoadPart, bunny00, LAMINA_CGAL_MESHES "/bunny00.off")->Unit(benchmark::kMillisecond);

}  // namespace
