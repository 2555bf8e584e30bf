#pragma once
// What a table scan's probing cost (DESIGN.md section 4.10): machine time by
// what the machine was doing, the probe moves and touches, the moves the
// machine refused, and the floor: the time the touches alone need at the
// configured feeds. Counted by the scan session across every process of a
// scan (the journal carries the totals over a restart).

#include <array>
#include <cstddef>
#include <cstdint>

#include <nlohmann/json.hpp>

namespace lamina::daemon {

/// What the machine spent a stretch of time on (report.json probing.by_kind).
enum class MotionKind : std::uint8_t {
  probing,   ///< measuring probe moves that touched (at touch_feed)
  misses,    ///< measuring probe moves that met nothing
  travel,    ///< moves in the level plane: hops, retracts, search lines, returns
  vertical,  ///< rises and descents
  homing,
  waits,     ///< the rest of the elapsed time: no motion (the host, pauses, faults)
};
inline constexpr std::size_t k_motion_kinds = 6;
const char* to_string(MotionKind kind) noexcept;

struct ProbingStats {
  double elapsed_s = 0;                ///< machine time of the scan
  std::uint64_t probe_moves = 0;       ///< measuring probe moves that ran (touched or missed)
  std::uint64_t touches = 0;
  std::uint64_t misses = 0;
  std::uint64_t refused_moves = 0;     ///< moves the machine refused or alarmed on
  std::uint64_t guarded_stops = 0;     ///< guarded travel that met the part and stopped (no refusal: the probe watched it)
  std::array<double, k_motion_kinds> by_kind_s{};  ///< waits is kept as elapsed minus the others
  /// Floor time the shorter approaches saved: for each touch from a start
  /// nearer than probe.approach, (approach - start distance) / touch_feed, s.
  double approach_saved_s = 0;
  std::uint64_t short_approaches = 0;  ///< touches probed from nearer than probe.approach
  /// Zero-length moves and probes the planner asked for and the session did
  /// not send (GRBL answers a zero-length probe with error:33).
  std::uint64_t degenerate_skipped = 0;

  double& operator[](MotionKind kind) noexcept { return by_kind_s[static_cast<std::size_t>(kind)]; }
  double operator[](MotionKind kind) const noexcept { return by_kind_s[static_cast<std::size_t>(kind)]; }
  /// Each touch travels `approach` at touch_feed, each miss approach + search.
  double floor_s(double approach_mm, double search_mm, double touch_feed_mm_per_min) const noexcept;
  /// Sets waits to what the other kinds leave of elapsed_s (never negative).
  void settle_waits() noexcept;
  ProbingStats& operator+=(const ProbingStats& more) noexcept;
  friend bool operator==(const ProbingStats&, const ProbingStats&) = default;
};

/// report.json `probing` (and the status's): the fields of section 4.10 plus
/// misses, guarded_stops, approach_saved_s, short_approaches, degenerate_skipped and ratio (elapsed / floor).
nlohmann::json to_json(const ProbingStats& stats, double approach_mm, double search_mm, double touch_feed_mm_per_min);

}  // namespace lamina::daemon
