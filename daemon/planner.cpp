#include "daemon/planner.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "drivers/errors.hpp"
#include "reconstruct/polygon_util.hpp"

namespace lamina::daemon {

namespace {

Point2 operator+(Point2 a, Point2 b) { return {a.x + b.x, a.y + b.y}; }
Point2 operator-(Point2 a, Point2 b) { return {a.x - b.x, a.y - b.y}; }
Point2 operator*(double k, Point2 a) { return {k * a.x, k * a.y}; }
double norm(Point2 a) { return std::hypot(a.x, a.y); }
Point2 unit(Point2 a) {
  const double n = norm(a);
  return n > 1e-12 ? Point2{a.x / n, a.y / n} : Point2{1, 0};
}
Point2 rotate(Point2 a, double radians) {
  const double c = std::cos(radians), s = std::sin(radians);
  return {c * a.x - s * a.y, s * a.x + c * a.y};
}
double distance(Point2 a, Point2 b) { return norm(a - b); }
double distance_to_segment(Point2 p, Point2 a, Point2 b) {
  const Point2 d = b - a;
  const double len2 = d.x * d.x + d.y * d.y;
  const double t = len2 > 0 ? std::clamp(((p.x - a.x) * d.x + (p.y - a.y) * d.y) / len2, 0.0, 1.0) : 0.0;
  return distance(p, a + t * d);
}

/// Clips the segment a->b to the envelope (Liang-Barsky). False when a is outside.
bool clip_to_envelope(const drivers::Envelope& e, const Vec3& a, Vec3& b) {
  if (!e.contains(a)) return false;
  double t_max = 1;
  const double start[3] = {a.x, a.y, a.z}, delta[3] = {b.x - a.x, b.y - a.y, b.z - a.z};
  const double lo[3] = {e.min.x, e.min.y, e.min.z}, hi[3] = {e.max.x, e.max.y, e.max.z};
  for (int k = 0; k < 3; ++k) {
    if (delta[k] > 0) t_max = std::min(t_max, (hi[k] - start[k]) / delta[k]);
    if (delta[k] < 0) t_max = std::min(t_max, (lo[k] - start[k]) / delta[k]);
  }
  t_max = std::max(0.0, t_max);
  // On the boundary up to rounding: clamp so the point is inside exactly.
  b = {std::clamp(a.x + t_max * delta[0], lo[0], hi[0]), std::clamp(a.y + t_max * delta[1], lo[1], hi[1]),
       std::clamp(a.z + t_max * delta[2], lo[2], hi[2])};
  return true;
}

}  // namespace

std::vector<double> level_positions(double z_min, double z_max, std::optional<double> spacing,
                                    std::optional<int> count) {
  std::vector<double> z;
  if (count && *count >= 2) {
    for (int i = 0; i < *count; ++i) z.push_back(z_min + (z_max - z_min) * i / (*count - 1));
  } else if (spacing && *spacing > 0) {
    const auto n = static_cast<long>(std::floor((z_max - z_min) / *spacing + 1e-9));
    for (long i = 0; i <= n; ++i) z.push_back(z_min + static_cast<double>(i) * *spacing);
  }
  return z;
}

drivers::Result<LevelPlan> LevelPlan::make(const Config& config) {
  const auto frame = make_plane_frame(config.scan.normal);
  if (!frame) return drivers::make_error(drivers::DeviceError::rejected, "the sweep normal is zero");
  const auto& e = config.machine.envelope;
  LevelPlan plan;
  plan.frame_ = *frame;
  plan.max_refine_depth_ = config.scan.adaptive ? config.scan.max_refine_depth : 0;
  const auto& s = config.scan;
  for (double z : level_positions(s.z_min, s.z_max, s.spacing, s.levels)) {
    for (int corner = 0; corner < 4; ++corner) {
      const Point2 q{(corner & 1) ? s.region_max[0] : s.region_min[0], (corner & 2) ? s.region_max[1] : s.region_min[1]};
      const Vec3 p = frame->to_machine(q, z);
      if (auto ok = e.check(p); !ok)
        return drivers::make_error(drivers::DeviceError::outside_envelope,
                                   "plan refused: the search region on level " + std::to_string(z) +
                                       " reaches outside the envelope (" + ok.error().message + ")");
      Vec3 lifted = p;
      lifted.z = config.machine.clearance_z;
      if (auto ok = e.check(lifted); !ok)
        return drivers::make_error(drivers::DeviceError::outside_envelope,
                                   "plan refused: clearance moves leave the envelope (" + ok.error().message + ")");
    }
    plan.levels_.push_back({plan.next_id_++, z, 0});
  }
  if (plan.levels_.empty()) return drivers::make_error(drivers::DeviceError::rejected, "plan refused: no levels");
  return plan;
}

const PlannedLevel* LevelPlan::find(std::uint32_t id) const noexcept {
  for (const auto& l : levels_)
    if (l.id == id) return &l;
  return nullptr;
}

std::optional<PlannedLevel> LevelPlan::refine(std::uint32_t below, std::uint32_t above) {
  std::size_t i = 0;
  while (i + 1 < levels_.size() && !(levels_[i].id == below && levels_[i + 1].id == above)) ++i;
  if (i + 1 >= levels_.size()) return std::nullopt;  // not neighbours (or unknown ids)
  const PlannedLevel& lo = levels_[i];
  const PlannedLevel& hi = levels_[i + 1];
  const int depth = std::max(lo.depth, hi.depth) + 1;
  if (depth > max_refine_depth_ || hi.z - lo.z < 1e-3) return std::nullopt;
  const PlannedLevel inserted{next_id_++, 0.5 * (lo.z + hi.z), depth};
  levels_.insert(levels_.begin() + static_cast<std::ptrdiff_t>(i + 1), inserted);
  return inserted;
}

WalkOptions WalkOptions::from(const Config& config, const PlaneFrame& frame) {
  WalkOptions o;
  o.frame = frame;
  o.envelope = config.machine.envelope;
  for (int k = 0; k < 2; ++k) o.region_min[k] = config.scan.region_min[k], o.region_max[k] = config.scan.region_max[k];
  o.clearance_z = config.machine.clearance_z;
  o.point_spacing = config.scan.point_spacing;
  o.approach = config.probe.approach;
  o.search = config.probe.search;
  o.retract = config.probe.retract;
  o.stylus_radius = config.probe.stylus_radius;
  o.curvature_spacing = config.scan.curvature_spacing;
  return o;
}

// ---------------------------------------------------------------- contour-follow

ContourFollower::ContourFollower(double z, WalkOptions options, std::vector<std::vector<Point2>> seeds)
    : z_(z), o_(std::move(options)) {
  const double u0 = o_.region_min[0], v0 = o_.region_min[1], u1 = o_.region_max[0], v1 = o_.region_max[1];
  // Lines across the region from each side, middle line first.
  const int lines = std::max(1, o_.seed_lines);
  for (int k = 0; k < lines; ++k) {
    const int m = (k % 2 ? -1 : 1) * ((k + 1) / 2);  // 0, 1, -1, 2, -2, ...
    const double f = 0.5 + static_cast<double>(m) / (lines + 1);
    const double u = u0 + f * (u1 - u0), v = v0 + f * (v1 - v0);
    const int across = static_cast<int>(lines_.size());
    lines_.push_back({{u0, v}, {u1, v}, {}});
    lines_.push_back({{u, v0}, {u, v1}, {}});
    seeds_.push_back({{u0, v}, {u1, v}, false, across});
    seeds_.push_back({{u1, v}, {u0, v}, false, across});
    seeds_.push_back({{u, v0}, {u, v1}, false, across + 1});
    seeds_.push_back({{u, v1}, {u, v0}, false, across + 1});
  }
  // From the level below: descend inside each seed contour (free space if
  // it bounds a hole) and probe outward toward it.
  for (const auto& contour : seeds) {
    if (contour.size() < 3) continue;
    Point2 c{0, 0};
    for (const auto& p : contour) c = c + p;
    c = (1.0 / static_cast<double>(contour.size())) * c;
    const Point2 toward = contour[0];
    const Point2 dir = unit(toward - c);
    seeds_.push_back({c, toward + (o_.search + o_.approach) * dir, true});
  }
  const double w = u1 - u0, h = v1 - v0;
  max_hits_ = static_cast<std::size_t>(4 * (w + h) / std::max(o_.point_spacing, 1e-3)) + 64;
  step_ = o_.point_spacing;
}

std::optional<ProbeMove> ContourFollower::make_move(Point2 start, Point2 target, bool lift) {
  ProbeMove move;
  const Vec3 s = o_.frame.to_machine(start, z_);
  Vec3 t = o_.frame.to_machine(target, z_);
  if (!o_.envelope.contains(s) || !clip_to_envelope(o_.envelope, s, t)) return std::nullopt;
  if (lift) {
    if (!exit_.empty()) {
      for (const auto& p : exit_) move.travel.push_back(o_.frame.to_machine(p, z_));
      Vec3 up = move.travel.back();
      up.z = o_.clearance_z;
      move.travel.push_back(up);
    }
    Vec3 above = s;
    above.z = o_.clearance_z;
    move.travel.push_back(above);
  }
  move.travel.push_back(s);
  move.target = t;
  move.direction = unit(target - start);
  for (const auto& p : move.travel)
    if (!o_.envelope.contains(p)) return std::nullopt;
  if (lift) exit_.clear();  // used: the stylus leaves by it
  return move;
}

bool ContourFollower::near_known_contour(const Point2& p) const {
  const double tolerance = 1.5 * o_.point_spacing;
  for (const auto& contour : contours_)
    for (std::size_t i = 0; i < contour.size(); ++i) {
      const Point2 a = o_.frame.to_plane(contour[i].position);
      const Point2 b = o_.frame.to_plane(contour[(i + 1) % contour.size()].position);
      if (distance_to_segment(p, a, b) < tolerance) return true;
    }
  return false;
}

void ContourFollower::begin_contour(const Point2& hit, const Vec3& position, const Point2& direction) {
  phase_ = Phase::follow;
  contours_.emplace_back();
  contours_.back().push_back({position, {o_.frame.u.x * direction.x + o_.frame.v.x * direction.y,
                                         o_.frame.u.y * direction.x + o_.frame.v.y * direction.y,
                                         o_.frame.u.z * direction.x + o_.frame.v.z * direction.y}});
  current_ = {hit};
  normal_ = -1.0 * direction;  // out of the material, back where the probe came from
  travelled_ = 0;
  misses_ = blocks_ = 0;
  turn_ = 0;
  step_ = o_.point_spacing;
  approach_ = o_.approach;
}

void ContourFollower::close_contour(bool closed) {
  if (!closed) ++open_contours_;
  if (contours_.back().size() < 3) {
    if (closed) ++open_contours_;
  }
  if (closed && current_.size() >= 3) seed_from_above(current_);
  current_.clear();
  phase_ = Phase::seek;
}

void ContourFollower::seed_from_above(const std::vector<Point2>& contour) {
  // A contour inside this one (a hole open from above, as in a lying torus,
  // or an island in a hole) cannot be reached from the border. Come down
  // at the centroid from clearance (the guarded descent stops on the part's
  // top when the centroid is in material) and probe out toward the contour.
  Point2 c{0, 0};
  for (const auto& p : contour) c = c + p;
  c = (1.0 / static_cast<double>(contour.size())) * c;
  for (const auto& seed : seeds_)
    if (seed.from_inside && distance(seed.start, c) < o_.point_spacing) return;  // already tried here
  const Point2 toward = contour.front();
  if (distance(toward, c) < 1e-6) return;
  const Point2 dir = unit(toward - c);
  seeds_.push_back({c, toward + (o_.search + o_.approach) * dir, true});
}

bool ContourFollower::seed_hidden_gaps() {
  // A contour can hide behind others on every seed line: probed from the
  // border, each line stops at the first contour it meets (the strands of a
  // knot, a part in the mouth of another). Where a line runs between two
  // known contours through free space that no probe has crossed, come down
  // in that gap and probe along the line to its far end.
  std::vector<std::vector<Point2>> polygons;
  for (const auto& contour : contours_) {
    if (contour.size() < 3) continue;
    polygons.emplace_back();
    for (const auto& hit : contour) polygons.back().push_back(o_.frame.to_plane(hit.position));
  }
  if (polygons.empty()) return false;
  bool added = false;
  for (std::size_t k = 0; k < lines_.size(); ++k) {
    Line& line = lines_[k];
    const Point2 d = unit(line.b - line.a);
    const double length = distance(line.a, line.b);
    std::vector<double> crossings;
    for (const auto& polygon : polygons)
      for (std::size_t i = 0; i < polygon.size(); ++i) {
        const Point2 p = polygon[i], q = polygon[(i + 1) % polygon.size()];
        // Signed distances of p and q from the line.
        const double dp = (p.x - line.a.x) * d.y - (p.y - line.a.y) * d.x;
        const double dq = (q.x - line.a.x) * d.y - (q.y - line.a.y) * d.x;
        if ((dp < 0) == (dq < 0)) continue;
        const double t = dp / (dp - dq);
        const Point2 x{p.x + t * (q.x - p.x), p.y + t * (q.y - p.y)};
        crossings.push_back((x.x - line.a.x) * d.x + (x.y - line.a.y) * d.y);
      }
    std::sort(crossings.begin(), crossings.end());
    for (std::size_t i = 0; i + 1 < crossings.size(); ++i) {
      const double lo = crossings[i], hi = crossings[i + 1];
      if (hi - lo < 3 * o_.point_spacing || lo <= 0 || hi >= length) continue;
      const Point2 mid = line.a + (0.5 * (lo + hi)) * d;
      int depth = 0;  // inside how many contours: 0 is outside the part
      for (const auto& polygon : polygons) depth += reconstruct::point_in_polygon(mid, polygon);
      if (depth != 0) continue;  // material, or a hole (islands there come from above)
      double covered = 0;
      for (const auto& [a, b] : line.known) covered += std::max(0.0, std::min(b, hi) - std::max(a, lo));
      if (hi - lo - covered < 2 * o_.point_spacing) continue;
      const double margin = std::min(o_.approach, 0.5 * (hi - lo));
      const Point2 start = line.a + (lo + margin) * d;
      const Point2 end = line.a + std::min(length, hi + o_.search) * d;
      seeds_.push_back({start, end, true, static_cast<int>(k)});
      line.known.emplace_back(lo, hi);  // tried: never again, whatever it finds
      added = true;
    }
  }
  return added;
}

void ContourFollower::plan_follow_probe() {
  // Travel direction keeps the material on the left: t = n rotated by +90 deg.
  const Point2 tangent = rotate(Point2{-normal_.y, normal_.x}, turn_);
  const Point2 outward = rotate(normal_, turn_);
  const Point2 last = current_.back();
  const Point2 predicted = last + step_ * tangent;
  const Point2 start = predicted + approach_ * outward;
  const Point2 target = predicted - o_.search * outward;
  pending_start_ = start;
  pending_dir_ = unit(target - start);
  pending_predicted_ = predicted;
  pending_outward_ = outward;
  const Point2 retract = last + std::min(o_.retract, approach_) * normal_;
  const Vec3 r = o_.frame.to_machine(retract, z_);
  // From the retract point to the next start is the guarded leg: at a
  // concave corner it meets the wall ahead and reports "blocked", and the
  // next try turns further out.
  auto m = make_move(start, target, false);
  if (m && o_.envelope.contains(r)) m->travel.insert(m->travel.begin(), r);
  pending_ = std::move(m);
}

std::optional<ProbeMove> ContourFollower::next() {
  while (phase_ != Phase::done) {
    if (phase_ == Phase::seek) {
      if (next_seed_ >= seeds_.size()) {
        // A few rounds: a contour found in a gap may shadow another.
        if (gap_rounds_ < 3 && seed_hidden_gaps()) {
          ++gap_rounds_;
          continue;
        }
        phase_ = Phase::done;
        break;
      }
      const Seed& seed = seeds_[next_seed_];
      pending_start_ = seed.start;
      pending_dir_ = unit(seed.end - seed.start);
      auto move = make_move(seed.start, seed.end, true);
      if (!move) {
        ++skipped_;
        ++next_seed_;
        continue;
      }
      ++probes_;
      return move;
    }
    // follow
    if (contours_.back().size() >= max_hits_) {
      close_contour(false);
      continue;
    }
    plan_follow_probe();
    if (!pending_) {  // the step would leave the envelope: treat it as a miss
      ++skipped_;
      report({ProbeReport::Kind::missed, {}});
      continue;
    }
    ++probes_;
    return pending_;
  }
  return std::nullopt;
}

bool ContourFollower::report(const ProbeReport& outcome) {
  if (phase_ == Phase::seek) {
    const Seed seed = seeds_[next_seed_++];
    if (seed.line >= 0 && outcome.kind != ProbeReport::Kind::blocked) {
      // What this probe has shown free of the line.
      Line& line = lines_[static_cast<std::size_t>(seed.line)];
      const Point2 d = unit(line.b - line.a);
      auto at = [&](const Point2& p) { return (p.x - line.a.x) * d.x + (p.y - line.a.y) * d.y; };
      const double s0 = at(seed.start);
      const double s1 = outcome.kind == ProbeReport::Kind::touched ? at(o_.frame.to_plane(outcome.position)) : at(seed.end);
      line.known.emplace_back(std::min(s0, s1), std::max(s0, s1));
    }
    if (outcome.kind != ProbeReport::Kind::touched) return false;
    const Point2 hit = o_.frame.to_plane(outcome.position);
    if (near_known_contour(hit)) return false;
    begin_contour(hit, outcome.position, unit(seed.end - seed.start));
    exit_ = {hit - o_.retract * unit(seed.end - seed.start), seed.start};
    return true;
  }
  if (phase_ != Phase::follow) return false;
  if (outcome.kind == ProbeReport::Kind::blocked) {
    if (++blocks_ > 6) return close_contour(false), false;
    if (outcome.contact) {
      // The guarded leg met a wall well out from the predicted contour: the
      // far side of a slot narrower than the approach. Start nearer, midway
      // to that wall, in the same direction.
      const Point2 c = o_.frame.to_plane(outcome.position);
      const Point2 d = c - pending_predicted_;
      const double room = d.x * pending_outward_.x + d.y * pending_outward_.y;
      if (room > 0.5 && room < approach_) {
        approach_ = 0.5 * room;
        return false;
      }
    }
    // The start was in material: the contour turns toward us (concave
    // corner). Turn the step outward and shorten it.
    turn_ -= std::numbers::pi / 6;  // the material is on the left of travel: turn right
    step_ = std::max(0.25 * o_.point_spacing, 0.5 * step_);
    return false;
  }
  if (outcome.kind == ProbeReport::Kind::missed) {
    // Nothing within search: the contour turns away (convex corner). Turn
    // the step toward the material.
    if (++misses_ > 6) return close_contour(false), false;
    turn_ += std::numbers::pi / 6;  // turn left, toward the material
    step_ = std::max(0.25 * o_.point_spacing, 0.5 * step_);
    return false;
  }
  const Point2 hit = o_.frame.to_plane(outcome.position);
  const Point2 previous = current_.back();
  const double moved = distance(hit, previous);
  if (moved < 1e-6) {  // no progress: treat like a miss to turn
    if (++misses_ > 6) return close_contour(false), false;
    turn_ += std::numbers::pi / 6;
    return false;
  }
  // Closed? The first hit lies on the step just made.
  if (current_.size() >= 4 && travelled_ > 3 * o_.point_spacing &&
      distance_to_segment(current_.front(), previous, hit) < 0.6 * o_.point_spacing)
    return close_contour(true), false;
  travelled_ += moved;
  const Point2 tangent = unit(hit - previous);
  const Point2 new_normal{tangent.y, -tangent.x};
  if (o_.curvature_spacing) {
    const double bend = std::acos(std::clamp(new_normal.x * normal_.x + new_normal.y * normal_.y, -1.0, 1.0));
    step_ = bend > 0.35 ? std::max(0.25 * o_.point_spacing, 0.5 * step_)
                        : std::min(o_.point_spacing, step_ * (bend < 0.1 ? 2.0 : 1.0));
  } else {
    step_ = o_.point_spacing;
  }
  normal_ = new_normal;
  approach_ = std::min(o_.approach, 1.25 * approach_);  // out of a slot, back to the configured approach
  turn_ = 0;
  misses_ = blocks_ = 0;
  current_.push_back(hit);
  const Vec3 d = o_.frame.to_machine(pending_dir_, 0);
  contours_.back().push_back({outcome.position, d});
  return true;
}

std::vector<Vec3> ContourFollower::leave_path() const {
  std::vector<Vec3> path;
  for (const auto& p : exit_) path.push_back(o_.frame.to_machine(p, z_));
  if (!path.empty()) {
    Vec3 up = path.back();
    up.z = o_.clearance_z;
    path.push_back(up);
  }
  for (const auto& p : path)
    if (!o_.envelope.contains(p)) return {};
  return path;
}

std::vector<LevelHit> ContourFollower::hits() const {
  std::vector<LevelHit> all;
  for (const auto& c : contours_) all.insert(all.end(), c.begin(), c.end());
  return all;
}

// ---------------------------------------------------------------- radial

RadialSweep::RadialSweep(double z, WalkOptions options, std::optional<Point2> centre) : z_(z), o_(std::move(options)) {
  centre_ = centre.value_or(Point2{0.5 * (o_.region_min[0] + o_.region_max[0]), 0.5 * (o_.region_min[1] + o_.region_max[1])});
  radius_ = 0.5 * std::min(o_.region_max[0] - o_.region_min[0], o_.region_max[1] - o_.region_min[1]);
  const double circumference_estimate = 2 * std::numbers::pi * radius_ * 0.5;
  rays_ = std::clamp<std::size_t>(static_cast<std::size_t>(circumference_estimate / std::max(o_.point_spacing, 1e-3)),
                                  16, 4096);
}

std::optional<ProbeMove> RadialSweep::next() {
  while (next_ray_ < rays_) {
    const double a = 2 * std::numbers::pi * static_cast<double>(next_ray_) / static_cast<double>(rays_);
    const Point2 dir{std::cos(a), std::sin(a)};
    const Point2 start = centre_ + radius_ * dir;
    last_dir_ = -1.0 * dir;
    ProbeMove move;
    const Vec3 s = o_.frame.to_machine(start, z_);
    Vec3 t = o_.frame.to_machine(centre_, z_);
    const bool first = next_ray_ == 0;
    ++next_ray_;
    if (!o_.envelope.contains(s) || !clip_to_envelope(o_.envelope, s, t)) continue;
    if (first) {
      Vec3 above = s;
      above.z = o_.clearance_z;
      if (!o_.envelope.contains(above)) continue;
      move.travel.push_back(above);
    }
    move.travel.push_back(s);
    move.target = t;
    move.direction = last_dir_;
    return move;
  }
  return std::nullopt;
}

bool RadialSweep::report(const ProbeReport& outcome) {
  if (outcome.kind != ProbeReport::Kind::touched) return false;
  hits_.push_back({outcome.position, o_.frame.to_machine(last_dir_, 0)});
  return true;
}

// ---------------------------------------------------------------- trace

std::vector<ThinSpan> trace_coverage(const AssembledLevel& level, double point_spacing, double gap_factor) {
  std::vector<ThinSpan> thin;
  const double gap = gap_factor * point_spacing;
  if (level.contours.empty()) {
    thin.push_back({{0, 0}, {0, 0}, 0});
    return thin;
  }
  for (const auto& c : level.contours)
    for (std::size_t i = 0; i < c.points.size(); ++i) {
      const Point2 a = c.points[i], b = c.points[(i + 1) % c.points.size()];
      const double d = distance(a, b);
      if (d > gap) thin.push_back({a, b, d});
    }
  return thin;
}

TraceCoverage::TraceCoverage(double z, double point_spacing, double gap_factor, int max_requests)
    : z_(z), point_spacing_(point_spacing), gap_factor_(gap_factor), max_requests_(max_requests) {}

std::optional<TraceCoverage::Request> TraceCoverage::next() const {
  if (accepted_ || requests_ >= max_requests_) return std::nullopt;
  return Request{z_, thin_, requests_ + 1};
}

void TraceCoverage::traced(const AssembledLevel& level) {
  ++requests_;
  thin_ = trace_coverage(level, point_spacing_, gap_factor_);
  accepted_ = thin_.empty();
}

}  // namespace lamina::daemon
