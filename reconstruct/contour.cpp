#include "reconstruct/contour.hpp"

#include <cmath>
#include <cstdio>
#include <string>

#include "reconstruct/segment_index.hpp"

namespace lamina::reconstruct {

const char* to_string(ErrorCode code) noexcept {
  switch (code) {
    case ErrorCode::kNonFinite: return "non-finite coordinate";
    case ErrorCode::kTooFewPoints: return "too few points";
    case ErrorCode::kSelfIntersection: return "self-intersection";
    case ErrorCode::kContoursCross: return "contours cross";
    case ErrorCode::kDuplicateLevel: return "duplicate level";
    case ErrorCode::kNotBetweenLevels: return "not between levels";
    case ErrorCode::kTooFewLevels: return "too few levels";
    case ErrorCode::kGeometryFailure: return "geometry failure";
  }
  return "unknown error";
}

namespace {

std::string format_number(double v) {
  char buffer[64];
  std::snprintf(buffer, sizeof buffer, "%.6g", v);
  return buffer;
}

std::string where_level(const RawLevel& level) {
  std::string s = "level z=" + format_number(level.z);
  if (level.source_line) s += " (line " + std::to_string(level.source_line) + ")";
  return s;
}

std::string where_contour(std::size_t index, const RawContour& contour) {
  std::string s = "contour " + std::to_string(index);
  if (contour.source_line) s += " (line " + std::to_string(contour.source_line) + ")";
  return s;
}

// Appended piece by piece: GCC 12 at -O3 warns (-Wrestrict, a false
// positive, GCC bug 105329) on "(" + std::string&& through its inlined insert.
std::string format_point(const Point2& p) {
  std::string s = "(";
  s += format_number(p.x);
  s += ", ";
  s += format_number(p.y);
  s += ')';
  return s;
}

Error make_error(ErrorCode code, const RawLevel& level, std::size_t contour, std::string what) {
  Error e;
  e.code = code;
  e.z = level.z;
  e.level_line = level.source_line;
  e.contour = contour;
  if (contour < level.contours.size()) e.contour_line = level.contours[contour].source_line;
  e.message = where_level(level);
  if (contour < level.contours.size()) e.message += ", " + where_contour(contour, level.contours[contour]);
  e.message += ": " + what;
  return e;
}

double distance(const Point2& a, const Point2& b) { return std::hypot(a.x - b.x, a.y - b.y); }

// Every point within tolerance of the line through the first point and the
// point farthest from it (a bow-tie has zero area but is not collinear: it
// is reported as a self-intersection instead).
bool all_collinear(const std::vector<Point2>& points, double tolerance_mm) {
  const Point2& a = points[0];
  std::size_t far = 0;
  for (std::size_t i = 1; i < points.size(); ++i)
    if (distance(points[i], a) > distance(points[far], a)) far = i;
  const Point2& b = points[far];
  const double length = distance(a, b);
  if (length <= tolerance_mm) return true;
  for (const Point2& p : points)
    if (std::abs((b.x - a.x) * (p.y - a.y) - (b.y - a.y) * (p.x - a.x)) / length > tolerance_mm) return false;
  return true;
}

}  // namespace

ContourRepairs clean_polygon(std::vector<Point2>& points, double tolerance_mm) {
  ContourRepairs repairs;
  bool changed = true;
  while (changed && points.size() >= 3) {
    changed = false;
    std::vector<Point2> kept;
    kept.reserve(points.size());
    // Duplicates: consecutive points within tolerance (including last-first).
    for (const Point2& p : points) {
      if (!kept.empty() && distance(kept.back(), p) <= tolerance_mm) {
        ++repairs.duplicates;
        changed = true;
        continue;
      }
      kept.push_back(p);
    }
    while (kept.size() >= 2 && distance(kept.back(), kept.front()) <= tolerance_mm) {
      kept.pop_back();
      ++repairs.duplicates;
      changed = true;
    }
    points.swap(kept);
    if (points.size() < 3) break;
    // Collinear points and spikes: b is dropped when it lies within tolerance
    // of the line through its neighbours a and c. Between a and c it is a
    // collinear point; beyond them the contour turns back (a spike).
    kept.clear();
    const std::size_t n = points.size();
    for (std::size_t i = 0; i < n; ++i) {
      const Point2& a = kept.empty() ? points[(i + n - 1) % n] : kept.back();
      const Point2& b = points[i];
      const Point2& c = points[(i + 1) % n];
      const double length = distance(a, c);
      const double cross = (b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x);
      const double dot = (b.x - a.x) * (c.x - a.x) + (b.y - a.y) * (c.y - a.y);
      const bool near_line = length > 0 ? std::abs(cross) / length <= tolerance_mm : true;
      if (near_line) {
        const bool between = length > 0 && dot >= 0 && dot <= length * length;
        if (between) ++repairs.collinear; else ++repairs.spikes;
        changed = true;
        continue;
      }
      kept.push_back(b);
    }
    points.swap(kept);
  }
  return repairs;
}

Result<CleanLevel> clean_level(const RawLevel& level, const ContourOptions& options) {
  if (!std::isfinite(level.z)) {
    Error e = make_error(ErrorCode::kNonFinite, level, k_no_index, "the level's z is not a finite number");
    return e;
  }
  CleanLevel out;
  out.z = level.z;
  out.source_line = level.source_line;
  for (std::size_t c = 0; c < level.contours.size(); ++c) {
    const RawContour& raw = level.contours[c];
    for (std::size_t i = 0; i < raw.points.size(); ++i) {
      const Point2& p = raw.points[i];
      if (!std::isfinite(p.x) || !std::isfinite(p.y)) {
        Error e = make_error(ErrorCode::kNonFinite, level, c,
                             "point " + std::to_string(i) + " has a NaN or infinite coordinate; drop the hit or re-probe");
        return e;
      }
    }
    Contour contour;
    contour.points = raw.points;
    contour.input_index = c;
    contour.source_line = raw.source_line;
    const ContourRepairs repairs = clean_polygon(contour.points, options.tolerance_mm);
    out.repairs.duplicates += repairs.duplicates;
    out.repairs.collinear += repairs.collinear;
    out.repairs.spikes += repairs.spikes;
    if (contour.points.size() < 3 || all_collinear(contour.points, options.tolerance_mm)) {
      Error e = make_error(ErrorCode::kTooFewPoints, level, c,
                           "fewer than 3 distinct, non-collinear points (" + std::to_string(raw.points.size()) +
                               " given); a contour needs an enclosed area: re-probe it");
      return e;
    }
    out.contours.push_back(std::move(contour));
  }
  // Every edge against every nearby edge of the level: one pass finds
  // self-intersections and crossings between contours.
  std::vector<Segment> segments;
  for (std::size_t c = 0; c < out.contours.size(); ++c)
    append_segments(out.contours[c].points, static_cast<std::uint32_t>(c), segments);
  for (const auto& [i, j] : near_pairs(segments, 0.0)) {
    const Segment& s = segments[i];
    const Segment& t = segments[j];
    const SegmentRelation relation = relate(s.a, s.b, t.a, t.b);
    if (relation == SegmentRelation::kDisjoint) continue;
    if (s.contour == t.contour) {
      const std::size_t n = out.contours[s.contour].points.size();
      const bool adjacent = (s.edge + 1) % n == t.edge || (t.edge + 1) % n == s.edge;
      if (adjacent && relation == SegmentRelation::kTouch) {
        // Adjacent edges share a vertex; they only touch elsewhere if one
        // folds back onto the other, which relate() reports as kOverlap.
        continue;
      }
      const Point2 at = relation == SegmentRelation::kCross ? crossing_point(s.a, s.b, t.a, t.b) : t.a;
      const std::size_t index = out.contours[s.contour].input_index;
      Error e = make_error(ErrorCode::kSelfIntersection, level, index,
                           std::string("edges ") + std::to_string(s.edge) + " and " + std::to_string(t.edge) +
                               (relation == SegmentRelation::kCross ? " cross" : " touch") + " near " +
                               format_point(at) + "; re-probe the contour in order");
      e.where = at;
      return e;
    }
    const std::size_t first = out.contours[s.contour].input_index, second = out.contours[t.contour].input_index;
    const Point2 at = relation == SegmentRelation::kCross ? crossing_point(s.a, s.b, t.a, t.b) : t.a;
    Error e = make_error(ErrorCode::kContoursCross, level, first,
                         std::string(relation == SegmentRelation::kCross ? "crosses" : "touches") + " " +
                             where_contour(second, level.contours[second]) + " near " + format_point(at) +
                             "; contours of a level must be disjoint: shift the level or re-probe");
    e.other_contour = second;
    e.where = at;
    return e;
  }
  return out;
}

}  // namespace lamina::reconstruct
