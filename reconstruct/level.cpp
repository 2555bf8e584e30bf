#include "reconstruct/level.hpp"

#include <algorithm>
#include <cstdio>
#include <map>
#include <string>
#include <utility>

#include "reconstruct/segment_index.hpp"

namespace lamina::reconstruct {

const char* to_string(WarningKind kind) noexcept {
  switch (kind) {
    case WarningKind::kRepair: return "repair";
    case WarningKind::kThinWall: return "thin-wall";
    case WarningKind::kPlateau: return "plateau";
    case WarningKind::kNonSimpleSlab: return "non-simple-slab";
    case WarningKind::kNumeric: return "numeric";
  }
  return "unknown";
}

const char* to_string(SuggestedAction action) noexcept {
  switch (action) {
    case SuggestedAction::kNone: return "none";
    case SuggestedAction::kShiftLevel: return "shift-level";
    case SuggestedAction::kInsertLevel: return "insert-level";
  }
  return "unknown";
}

std::size_t Level::point_count() const noexcept {
  std::size_t n = 0;
  for (const Contour& c : contours) n += c.points.size();
  return n;
}

namespace {

RawLevel rounded_to_float(const RawLevel& raw) {
  RawLevel rounded = raw;
  rounded.z = to_float_grid(raw.z);
  for (RawContour& c : rounded.contours)
    for (Point2& p : c.points) p = {to_float_grid(p.x), to_float_grid(p.y)};
  return rounded;
}

bool float_exact(const CleanLevel& level) {
  if (!on_float_grid(level.z)) return false;
  for (const Contour& c : level.contours)
    for (const Point2& p : c.points)
      if (!on_float_grid(p.x) || !on_float_grid(p.y)) return false;
  return true;
}

}  // namespace

Result<Level> prepare_level(const RawLevel& raw, const LevelOptions& options) {
  Result<CleanLevel> clean = options.float_grid ? clean_level(rounded_to_float(raw), options.contour)
                                                : clean_level(raw, options.contour);
  bool kept_in_double = false;
  if (!clean && options.float_grid) {
    // Rounding to float32 broke the level (two contours closer than its
    // resolution now touch): keep it as given, if it is valid so.
    clean = clean_level(raw, options.contour);
    if (!clean) return clean.error();
    kept_in_double = true;
  }
  if (!clean) return clean.error();
  Level level;
  level.float_exact = float_exact(clean.value());
  level.z = clean.value().z;
  level.source_line = clean.value().source_line;
  level.contours = std::move(clean.value().contours);
  level.repairs = clean.value().repairs;
  level.forest = build_forest(level.contours);
  char buffer[256];
  if (kept_in_double) {
    std::snprintf(buffer, sizeof buffer,
                  "level z=%.9g: its contours come closer than float32 resolution (rounded, they would touch or cross): "
                  "kept in double precision; PLY files are then written in double, STL only if its rounding "
                  "keeps the mesh valid",
                  level.z);
    level.warnings.push_back({WarningKind::kNumeric, level.z, SuggestedAction::kNone, level.z, buffer});
  }
  if (level.repairs.total() > 0) {
    std::snprintf(buffer, sizeof buffer,
                  "level z=%.6g: cleaning removed %zu duplicate, %zu collinear and %zu spike points", level.z,
                  level.repairs.duplicates, level.repairs.collinear, level.repairs.spikes);
    level.warnings.push_back({WarningKind::kRepair, level.z, SuggestedAction::kNone, level.z, buffer});
  }
  // Thin walls: the closest approach of every pair of distinct contours
  // closer than the tolerance.
  if (options.thin_wall_mm > 0 && level.contours.size() > 1) {
    std::vector<Segment> segments;
    for (std::size_t c = 0; c < level.contours.size(); ++c)
      append_segments(level.contours[c].points, static_cast<std::uint32_t>(c), segments);
    std::map<std::pair<std::uint32_t, std::uint32_t>, double> closest;
    for (const auto& [i, j] : near_pairs(segments, 0.5 * options.thin_wall_mm)) {
      const Segment& s = segments[i];
      const Segment& t = segments[j];
      if (s.contour == t.contour) continue;
      const double d = segment_distance(s.a, s.b, t.a, t.b);
      if (d >= options.thin_wall_mm) continue;
      const auto key = std::minmax(s.contour, t.contour);
      auto [it, inserted] = closest.emplace(key, d);
      if (!inserted && d < it->second) it->second = d;
    }
    for (const auto& [pair, d] : closest) {
      std::snprintf(buffer, sizeof buffer,
                    "level z=%.6g: contours %zu and %zu are %.3g mm apart (thin wall below %.3g mm): the section "
                    "may not be a manifold; shift the level by a fraction of the spacing",
                    level.z, level.contours[pair.first].input_index, level.contours[pair.second].input_index, d,
                    options.thin_wall_mm);
      level.warnings.push_back({WarningKind::kThinWall, level.z, SuggestedAction::kShiftLevel, level.z, buffer});
    }
  }
  return level;
}

}  // namespace lamina::reconstruct
