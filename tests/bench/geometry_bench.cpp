// Area and perimeter of a level-sized polygon (the inner loop of likeness).
#include <cmath>
#include <numbers>
#include <vector>

#include <benchmark/benchmark.h>

#include "reconstruct/geometry.hpp"

namespace {

std::vector<lamina::reconstruct::Point2> circle(int n) {
  std::vector<lamina::reconstruct::Point2> points;
  for (int i = 0; i < n; ++i) {
    const double a = 2 * std::numbers::pi * i / n;
    points.push_back({150 + 25 * std::cos(a), 150 + 25 * std::sin(a)});
  }
  return points;
}

void BM_SignedArea(benchmark::State& state) {
  const auto polygon = circle(static_cast<int>(state.range(0)));
  for (auto _ : state) benchmark::DoNotOptimize(lamina::reconstruct::signed_area(polygon));
  state.SetItemsProcessed(state.iterations() * state.range(0));
}
BENCHMARK(BM_SignedArea)->Arg(100)->Arg(1000)->Arg(10000);

}  // namespace
