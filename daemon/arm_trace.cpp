// Arms: a level from the operator's traces, asked again where coverage is thin.
#include "daemon/scan_session_internal.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <span>
#include <variant>

#include <spdlog/logger.h>

#include "daemon/level_assembly.hpp"
#include "daemon/planner.hpp"
#include "daemon/scan_parts.hpp"

namespace lamina::daemon {

using protocol::ScanState;

std::optional<Trace> ScanSession::next_trace(Run& run) {
  while (true) {
    if (!checkpoint()) return std::nullopt;
    auto next = run.trace->next(std::chrono::milliseconds(100));
    if (auto* t = std::get_if<Trace>(&next)) return std::move(*t);
    if (auto* e = std::get_if<drivers::Error>(&next)) {
      if (!fault(run, *e)) return std::nullopt;
      run.trace->start();
    }
  }
}

bool ScanSession::take_trace(Run& run, Level& level, const Trace& trace, double tolerance) {
  std::size_t off_plane = 0;
  std::vector<journal::Record> records;
  records.reserve(trace.points.size());
  auto sequence = static_cast<std::uint32_t>(level.hits.size());
  for (const auto& p : trace.points) {
    if (std::abs(run.frame.level_of(p) - level.z) > tolerance) {
      ++off_plane;
      continue;
    }
    records.push_back(journal::Hit{level.id, sequence++, p, {0, 0, 0}});
  }
  // One trace's points are journaled together, before any is used.
  if (auto r = run.journal->append(std::span<const journal::Record>(records)); !r) {
    set_state(ScanState::fault, r.error().message);
    return false;
  }
  for (const auto& record : records) level.hits.push_back(std::get<journal::Hit>(record));
  // A take-point press is the arm's touch (and its probe move).
  run.probing.touches += trace.points.size();
  run.probing.probe_moves += trace.points.size();
  if (!trace.points.empty()) {
    const auto& last = trace.points.back();  // where the operator's stylus was last
    parts_.record->set_stylus({last.x, last.y, last.z});
  }
  if (off_plane > 0) {
    char text[256];
    std::snprintf(text, sizeof text, "level z=%.3f: %zu traced point(s) more than %.2f mm off the plane: ignored",
                  level.z, off_plane, tolerance);
    parts_.record->warning(text);
  }
  return true;
}

bool ScanSession::trace_level(Run& run, Level& level, std::uint64_t finished_hits) {
  // The operator holds the stylus on the level plane by hand: points within
  // a quarter of the level spacing (of this refinement depth) belong to it.
  const double spacing = run.planned.size() >= 2 ? std::abs(run.planned[1] - run.planned[0])
                                                 : config_.scan.spacing.value_or(config_.scan.point_spacing);
  const double tolerance = 0.25 * spacing / std::pow(2.0, level.depth);
  const auto options = assembly_options(config_);
  TraceCoverage coverage(level.z, config_.scan.point_spacing, config_.scan.gap_factor);
  if (!run.trace) {
    run.trace = std::make_unique<TraceStream>(parts_.device);
    run.trace->start();
  }
  if (parts_.log) parts_.log->info("level z={:.3f}: trace it now (points within {:.2f} mm of the plane)", level.z, tolerance);
  char text[256];
  while (auto request = coverage.next()) {
    if (request->attempt > 1) {
      const auto longest = std::max_element(request->thin.begin(), request->thin.end(),
                                            [](const ThinSpan& a, const ThinSpan& b) { return a.length < b.length; });
      std::snprintf(text, sizeof text,
                    "level z=%.3f: %zu thin span(s), the longest %.1f mm from (%.1f, %.1f) to (%.1f, %.1f): trace "
                    "them again (attempt %d)",
                    level.z, request->thin.size(), longest->length, longest->from.x, longest->from.y, longest->to.x,
                    longest->to.y, request->attempt);
      parts_.record->warning(text);
    }
    std::optional<Trace> trace = next_trace(run);
    if (!trace) return false;
    if (trace->points.empty()) {  // "end of level" alone: nothing to trace here
      if (parts_.log) parts_.log->info("level z={:.3f}: the operator reports nothing to trace", level.z);
      break;
    }
    std::vector<double> heights;
    for (const auto& p : trace->points) heights.push_back(run.frame.level_of(p));
    std::nth_element(heights.begin(), heights.begin() + heights.size() / 2, heights.end());
    const double traced_z = heights[heights.size() / 2];
    if (std::abs(traced_z - level.z) > tolerance) {
      if (traced_z > level.z) {
        // The operator has moved on to a later level: keep that trace for it
        // and take this one as it is.
        run.trace->put_back(std::move(*trace));
        if (parts_.log) parts_.log->info("level z={:.3f}: the operator moved on to z={:.3f}", level.z, traced_z);
        break;
      }
      std::snprintf(text, sizeof text, "a trace at z=%.3f (%zu points) matches no level being scanned: ignored",
                    traced_z, trace->points.size());
      parts_.record->warning(text);
      continue;
    }
    if (!take_trace(run, level, *trace, tolerance)) return false;
    parts_.record->set_hits(finished_hits + level.hits.size());
    std::vector<LevelHit> hits;
    for (const auto& h : level.hits) hits.push_back({h.position, h.direction});
    coverage.traced(assemble_level(hits, level.z, run.frame, options));
  }
  if (!coverage.accepted() && !level.hits.empty()) {
    std::snprintf(text, sizeof text, "level z=%.3f: still thin after the operator's traces; it is used as it is", level.z);
    parts_.record->warning(text);
  }
  return true;
}

}  // namespace lamina::daemon
