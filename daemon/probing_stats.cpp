#include "daemon/probing_stats.hpp"

#include <algorithm>

namespace lamina::daemon {

const char* to_string(MotionKind kind) noexcept {
  switch (kind) {
    case MotionKind::probing: return "probing";
    case MotionKind::misses: return "misses";
    case MotionKind::travel: return "travel";
    case MotionKind::vertical: return "vertical";
    case MotionKind::homing: return "homing";
    case MotionKind::waits: return "waits";
  }
  return "unknown";
}

double ProbingStats::floor_s(double approach_mm, double search_mm, double touch_feed_mm_per_min) const noexcept {
  if (!(touch_feed_mm_per_min > 0)) return 0;
  const double per_mm = 60.0 / touch_feed_mm_per_min;
  return static_cast<double>(touches) * approach_mm * per_mm +
         static_cast<double>(misses) * (approach_mm + search_mm) * per_mm;
}

void ProbingStats::settle_waits() noexcept {
  double moving = 0;
  for (std::size_t k = 0; k < k_motion_kinds; ++k)
    if (k != static_cast<std::size_t>(MotionKind::waits)) moving += by_kind_s[k];
  (*this)[MotionKind::waits] = std::max(0.0, elapsed_s - moving);
}

ProbingStats& ProbingStats::operator+=(const ProbingStats& more) noexcept {
  elapsed_s += more.elapsed_s;
  probe_moves += more.probe_moves;
  touches += more.touches;
  misses += more.misses;
  refused_moves += more.refused_moves;
  guarded_stops += more.guarded_stops;
  for (std::size_t k = 0; k < k_motion_kinds; ++k) by_kind_s[k] += more.by_kind_s[k];
  approach_saved_s += more.approach_saved_s;
  short_approaches += more.short_approaches;
  degenerate_skipped += more.degenerate_skipped;
  return *this;
}

nlohmann::json to_json(const ProbingStats& stats, double approach_mm, double search_mm, double touch_feed_mm_per_min) {
  nlohmann::json by_kind = nlohmann::json::object();
  for (std::size_t k = 0; k < k_motion_kinds; ++k) by_kind[to_string(static_cast<MotionKind>(k))] = stats.by_kind_s[k];
  const double floor = stats.floor_s(approach_mm, search_mm, touch_feed_mm_per_min);
  return {{"elapsed_s", stats.elapsed_s},
          {"touches", stats.touches},
          {"misses", stats.misses},
          {"probe_moves", stats.probe_moves},
          {"refused_moves", stats.refused_moves},
          {"guarded_stops", stats.guarded_stops},
          {"by_kind", std::move(by_kind)},
          {"floor_s", floor},
          {"ratio", floor > 0 ? nlohmann::json(stats.elapsed_s / floor) : nlohmann::json(nullptr)},
          {"approach_saved_s", stats.approach_saved_s},
          {"short_approaches", stats.short_approaches},
          {"degenerate_skipped", stats.degenerate_skipped}};
}

}  // namespace lamina::daemon
