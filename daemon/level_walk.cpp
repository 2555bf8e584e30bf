#include "daemon/level_walk.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "daemon/plane_geometry.hpp"

namespace lamina::daemon {

using namespace plane;

namespace {

constexpr int k_seek_tries = 3;          // points of one predicted contour tried before it is given up
constexpr int k_route_failures = 3;      // blocked routes to one target before the task is dropped

/// The outward normal (away from the material) at vertex i of a closed polygon.
Point2 outward_normal(const std::vector<Point2>& polygon, std::size_t i, bool hole) {
  const std::size_t n = polygon.size();
  const Point2 t = unit(polygon[(i + 1) % n] - polygon[(i + n - 1) % n]);
  const bool ccw = twice_area(polygon) > 0;
  // Counter-clockwise: the interior is on the left, so "out of the polygon"
  // is to the right. A hole's material is outside it: away from the
  // material is into the polygon.
  const Point2 right{t.y, -t.x};
  return (ccw != hole) ? right : -1.0 * right;
}

double distance_to_polyline(Point2 p, const std::vector<Point2>& points, bool closed) {
  double best = std::numeric_limits<double>::infinity();
  if (points.size() == 1) return distance(p, points[0]);
  for (std::size_t i = 1; i < points.size(); ++i) best = std::min(best, distance_to_segment(p, points[i - 1], points[i]));
  if (closed && points.size() > 2) best = std::min(best, distance_to_segment(p, points.back(), points.front()));
  return best;
}

/// The certified fence vertex nearest `near` that `usable(vertex, near)` accepts.
template <class Usable>
std::optional<Point2> fence_vertex(const SearchMap& map, Point2 near, const Usable& usable) {
  std::optional<Point2> best;
  if (!map.surveyed) return best;
  for (const auto& fence : map.fences) {
    if (!fence.certified) continue;
    for (const Point2& v : fence.polygon()) {
      if (!usable(v, near)) continue;
      if (!best || distance(v, near) < distance(*best, near)) best = v;
    }
  }
  return best;
}

}  // namespace

LevelWalk::LevelWalk(const WalkOptions& options, WalkContext context)
    : o_(options), z_(context.z), context_(std::move(context)), own_map_(3), at_(context_.at) {
  // Predictions: the nearest finished level's contours, then the other
  // side's (a level inserted between two) where they add something.
  for (const auto& level : context_.nearby) {
    for (const auto& contour : level.contours)
      if (contour.points.size() >= 3) seeks_.push_back({contour.points, contour.hole, 0, false});
    if (!seeks_.empty()) break;  // one side is enough to seed; the search finds the rest
  }
  predicted_ = seeks_.size();
}

bool LevelWalk::on_level(const Vec3& p) const { return std::abs(level_of(p) - z_) < 1e-3; }

Point2 LevelWalk::reference() const {
  if (started_) return plane(at_);
  for (const auto& level : context_.nearby)
    if (level.last_hit) return *level.last_hit;
  return {o_.region_min[0], o_.region_min[1]};
}

bool LevelWalk::near_found(Point2 p, double tolerance) const {
  for (const auto& c : found_)
    if (distance_to_polyline(p, c.points, c.closed) < tolerance) return true;
  for (const Point2& q : touches_on_followed_)
    if (distance(p, q) < tolerance) return true;
  if (trace_ && distance_to_polyline(p, trace_->points(), false) < tolerance) return true;
  return false;
}

bool LevelWalk::on_followed(Point2 touch, Point2 direction) const {
  // Within half a spacing of a closed contour's polygon (its chords stray
  // from the ball-centre path by their sagitta: up to about a stylus radius
  // round a sharp corner probed every point_spacing) and probed toward the
  // same material as that contour's hits there. A different wall that near
  // has its material on the other side (the far side of a slot, a
  // neighbouring branch): the same side that near would be the same wall.
  const double tolerance = 0.5 * o_.point_spacing;
  for (const auto& c : found_) {
    if (!c.closed || c.points.size() < 3 || c.directions.size() != c.points.size()) continue;
    const std::size_t n = c.points.size();
    for (std::size_t i = 0; i < n; ++i) {
      const std::size_t j = (i + 1) % n;
      if (distance_to_segment(touch, c.points[i], c.points[j]) >= tolerance) continue;
      if (dot(direction, c.directions[i] + c.directions[j]) > 0) return true;
    }
  }
  return false;
}

bool LevelWalk::inside_found_hole(Point2 p, double margin) const {
  for (const auto& c : found_)
    if (c.hole && c.points.size() >= 3 && (inside(p, c.points) || distance_to_polyline(p, c.points, true) < margin))
      return true;
  return false;
}

bool LevelWalk::clear(Point2 a, Point2 b) const {
  const double margin = o_.stylus_radius;
  for (const auto& c : found_)
    if (c.points.size() >= 3 && segment_meets(a, b, c.points, margin)) return false;
  if (trace_ && trace_->points().size() >= 3 && segment_meets(a, b, trace_->points(), margin)) return false;
  for (const auto& s : seeks_)
    if (!s.done && segment_meets(a, b, s.points, margin)) return false;
  return true;
}

std::vector<Leg> LevelWalk::from_above(Point2 to, bool known_free) const {
  std::vector<Leg> legs;
  const auto usable = [&](Point2 v, Point2 near) {
    return o_.envelope.contains(machine(v)) && o_.envelope.contains(above(v)) && clear(v, near);
  };
  // Off the level by way of the fence when the stylus stands on it: straight
  // up from beside a contour meets whatever overhangs it (the bulge of a
  // part's lower half), and the rise would then go back along the whole
  // trail; the survey walked the fence's columns at every height.
  if (on_level(at_))
    if (const auto v = fence_vertex(map(), plane(at_), usable); v && distance(*v, plane(at_)) > 1e-3)
      legs.push_back({machine(*v), Leg::Kind::guarded});
  legs.push_back({above(plane(at_)), Leg::Kind::escape});
  legs.push_back({above(to), Leg::Kind::guarded});
  // A descent that meets the part stays just above it (the column it came down is free).
  legs.push_back({machine(to), known_free ? Leg::Kind::plain : Leg::Kind::guarded, o_.stylus_radius});
  return legs;
}

std::vector<Leg> LevelWalk::route(Point2 to) {
  // After a blocked route: by way of the fence first, then straight down.
  // Down at the certified fence's vertex nearest `to` with a clear way
  // across: the survey walked that column at every height of the scan, so
  // an overhang above the level (the bulge of a part's lower half) does not
  // stop the descent the way it stops one straight down at `to`.
  const auto by_fence = [&](Point2 target) {
    const auto usable = [&](Point2 v, Point2 near) {
      return o_.envelope.contains(machine(v)) && o_.envelope.contains(above(v)) && clear(v, near);
    };
    const auto best = fence_vertex(map(), target, usable);
    if (!best) return from_above(target, false);
    std::vector<Leg> legs;
    if (on_level(at_) && clear(plane(at_), *best))
      legs.push_back({machine(*best), Leg::Kind::guarded});  // across to the fence on the level
    else
      legs = from_above(*best, false);
    if (distance(*best, target) > 1e-3) legs.push_back({machine(target), Leg::Kind::guarded});
    return legs;
  };
  if (route_failures_ == 1) return by_fence(to);
  if (route_failures_ > 1 && route_failures_ < k_route_failures) return from_above(to, false);
  const Point2 here = plane(at_);
  double level = z_;
  std::vector<Leg> legs;
  if (!on_level(at_)) {
    const double gap = level_of(at_) - z_;
    // From the level below (the walk before this one): across there, where
    // its contours are known, then up at the target, which lies outside
    // them. From above (on top of the part after the hole descents, or at
    // clearance): by way of the fence, since what stands above this level
    // may overhang the target.
    if (gap < 0 && -gap <= 2.5 * o_.level_spacing + 1e-6) {
      level = level_of(at_);
    } else if (gap > 0) {
      return by_fence(to);
    } else {
      return from_above(to, false);
    }
  }
  if (!in_plane(here, to, level, legs)) return from_above(to, false);
  if (level != z_) legs.push_back({machine(to), Leg::Kind::guarded, o_.stylus_radius});
  return legs;
}

bool LevelWalk::in_plane(Point2 from, Point2 to, double level, std::vector<Leg>& legs) const {
  auto at = [&](Point2 p) { return o_.frame.to_machine(p, level); };
  if (clear(from, to)) {
    legs.push_back({at(to), Leg::Kind::guarded});
    return true;
  }
  // Around what is in the way: through a corner of its box, pushed out.
  const double out = o_.stylus_radius + o_.approach;
  std::vector<Point2> corners;
  auto add_box = [&](const std::vector<Point2>& points) {
    if (points.size() < 3 || !segment_meets(from, to, points, o_.stylus_radius)) return;
    const auto box = reconstruct::bounding_box(points);
    corners.push_back({box.x0 - out, box.y0 - out});
    corners.push_back({box.x1 + out, box.y0 - out});
    corners.push_back({box.x1 + out, box.y1 + out});
    corners.push_back({box.x0 - out, box.y1 + out});
  };
  for (const auto& c : found_) add_box(c.points);
  if (trace_) add_box(trace_->points());
  for (const auto& s : seeks_)
    if (!s.done) add_box(s.points);
  std::sort(corners.begin(), corners.end(), [&](Point2 a, Point2 b) {
    return distance(from, a) + distance(a, to) < distance(from, b) + distance(b, to);
  });
  for (const Point2& w : corners) {
    if (!o_.envelope.contains(at(w))) continue;
    if (clear(from, w) && clear(w, to)) {
      legs.push_back({at(w), Leg::Kind::guarded});
      legs.push_back({at(to), Leg::Kind::guarded});
      return true;
    }
  }
  return false;
}

// ---------------------------------------------------------------- stepping

std::optional<Step> LevelWalk::next() {
  while (true) {
    if (pending_) {
      auto step = std::move(*pending_);
      pending_.reset();
      return step;
    }
    if (trace_) {
      if (auto step = trace_->next()) {
        action_ = Action::follow;
        return step;
      }
      finish_trace();
      continue;
    }
    switch (phase_) {
      case Phase::predicted:
        if (auto step = start_next_seek()) return step;
        phase_ = Phase::search;
        break;
      case Phase::search:
        if (auto step = start_next_sweep()) return step;
        phase_ = Phase::holes;
        break;
      case Phase::holes:
        if (auto step = start_next_descent()) return step;
        phase_ = Phase::done;
        break;
      case Phase::done: return std::nullopt;
    }
  }
}

void LevelWalk::probe_toward(Point2 contact, const std::string& found_by, bool hole) {
  const Point2 from = plane(at_);
  Point2 d = contact - from;
  if (norm(d) < 1e-3) return;  // nowhere to probe from (the contact is where the stylus stands)
  d = unit(d);
  Vec3 target = machine(contact + o_.search * d);
  if (!clip_to_envelope(o_.envelope, at_, target)) return;
  Step step;
  step.purpose = found_by == "search" ? "search" : found_by == "hole search" ? "holes" : "seek";
  step.probe = target;
  step.direction = d;
  step.approach = distance(from, contact);
  pending_ = std::move(step);
  action_ = Action::contact_probe;
  probe_found_by_ = found_by;
  probe_hole_ = hole;
  probe_direction_ = d;
}

bool LevelWalk::report(const StepReport& outcome) {
  at_ = outcome.at;
  started_ = true;
  const Point2 contact = plane(outcome.contact);
  const bool last_leg_blocked = outcome.kind == StepReport::Kind::blocked;
  switch (action_) {
    case Action::follow:
      return trace_ ? trace_->report(outcome) : false;
    case Action::contact_probe:
      action_ = Action::none;
      if (outcome.kind != StepReport::Kind::touched) return false;
      if (on_followed(contact, probe_direction_)) {
        // The touch lies on a contour this walk followed already (a seek of
        // a predicted contour another one's trace covered, a search line
        // that met a followed wall off its polygon round a corner). Following
        // it again would hand the assembly the same loop twice, and the two
        // traces of one wall cross each other at every other hit. Kept, so
        // later lines know the wall there.
        touches_on_followed_.push_back(contact);
        return false;
      }
      trace_ = std::make_unique<ContourTrace>(o_, z_, contact, probe_direction_, plane(at_));
      trace_found_by_ = probe_found_by_;
      trace_hole_ = probe_hole_;
      return true;
    case Action::seek: {
      action_ = Action::none;
      auto& seek = seeks_[*seeking_];
      if (last_leg_blocked && outcome.leg + 1 == route_legs_) {
        route_failures_ = 0;
        ++seek.tries;
        probe_toward(contact, seek.hole ? "prediction (hole)" : "prediction", seek.hole);
      } else if (last_leg_blocked) {
        handle_route_block(contact, outcome.at);
      } else if (outcome.kind == StepReport::Kind::refused) {
        ++seek.tries;
      } else {  // the line met nothing: try another point of the contour
        route_failures_ = 0;
        ++seek.tries;
      }
      return false;
    }
    case Action::sweep: {
      action_ = Action::none;
      auto& line = lines_[sweep_line_];
      const double lo = std::min(sweep_from_, sweep_to_), hi = std::max(sweep_from_, sweep_to_);
      if (last_leg_blocked && outcome.leg + 1 == route_legs_) {
        route_failures_ = 0;
        const double at = dot(contact - line.a, unit(line.b - line.a));
        // Swept up to the contact; past it, a stylus diameter is skipped for
        // a known contour (its wall bulged past the polygon's).
        const bool known = near_found(contact, std::max(o_.point_spacing, 2 * o_.stylus_radius));
        const double skip = known ? 2 * o_.stylus_radius : 0;
        if (sweep_to_ > sweep_from_) line.todo = subtract(line.todo, {{lo, std::min(hi, at + skip)}});
        else line.todo = subtract(line.todo, {{std::max(lo, at - skip), hi}});
        search_mm_ += std::abs(at - sweep_from_);
        if (!known) probe_toward(contact, "search", false);
      } else if (last_leg_blocked) {
        handle_route_block(contact, outcome.at);
      } else {
        route_failures_ = 0;
        line.todo = subtract(line.todo, {{lo, hi}});
        if (outcome.kind == StepReport::Kind::done) {
          ++sweeps_;
          search_mm_ += hi - lo;
        }
      }
      return false;
    }
    case Action::descend: {
      action_ = Action::none;
      const auto cell = cells_[next_cell_];
      if (last_leg_blocked && outcome.leg + 1 == route_legs_) {
        // The column is covered above this level: free down to the contact.
        route_failures_ = 0;
        ++descents_;
        map().record(cell, level_of(outcome.contact), true, descent_from_clearance_);
        tour_level_ = level_of(outcome.contact);
        ++next_cell_;
      } else if (last_leg_blocked) {
        // The hop at the descents' height met the part: over the top next.
        tour_level_.reset();
        ++route_failures_;
        if (route_failures_ >= k_route_failures) ++next_cell_, route_failures_ = 0;
      } else if (outcome.kind == StepReport::Kind::refused) {
        ++next_cell_;
        tour_level_.reset();
      } else {
        // Free down to this level inside material: a hole. Its wall is
        // between here and the contour around it.
        route_failures_ = 0;
        ++descents_;
        map().record(cell, z_, false, descent_from_clearance_);
        tour_level_.reset();
        ++next_cell_;
        hole_seed_ = plane(at_);
        // Toward the nearest point of the outer contour it lies in.
        Point2 best{};
        double best_d = std::numeric_limits<double>::infinity();
        for (const auto& c : found_) {
          if (c.hole || c.points.size() < 3 || !inside(hole_seed_, c.points)) continue;
          for (const auto& p : c.points)
            if (distance(p, hole_seed_) < best_d) best_d = distance(p, hole_seed_), best = p;
        }
        if (std::isfinite(best_d) && best_d > 1e-3) {
          const Point2 d = unit(best - hole_seed_);
          Vec3 end = machine(best + o_.search * d);
          if (clip_to_envelope(o_.envelope, at_, end)) {
            Step step;
            step.purpose = "holes";
            step.travel.push_back({end, Leg::Kind::guarded, backoff()});
            pending_ = std::move(step);
            action_ = Action::hole_line;
            route_legs_ = 1;
          }
        }
      }
      return false;
    }
    case Action::hole_line:
      action_ = Action::none;
      if (last_leg_blocked) probe_toward(contact, "hole search", true);
      return false;
    case Action::none: return false;
  }
  return false;
}

void LevelWalk::handle_route_block(Point2 contact, const Vec3& at) {
  (void)at;
  ++route_blocks_;
  const double tolerance = std::max(o_.point_spacing, 2 * o_.stylus_radius) + growth();
  bool known = near_found(contact, tolerance);
  for (const auto& s : seeks_)
    if (!s.done && distance_to_polyline(contact, s.points, true) < tolerance) known = true;
  // A contact straight above or below the stylus (a descent or a rise met
  // the part) cannot be probed in the plane: the way is blocked, as by
  // something known.
  if (distance(contact, plane(at_)) < 0.1) known = true;
  if (known) {
    // Something known is in the way: over the top next time, then give up.
    if (++route_failures_ >= k_route_failures) {
      route_failures_ = 0;
      if (phase_ == Phase::predicted && seeking_) {
        if (seeks_[*seeking_].hole) ++unreachable_holes_;
        seeks_[*seeking_].tries = k_seek_tries;
      }
      if (phase_ == Phase::search) lines_[sweep_line_].todo = subtract(lines_[sweep_line_].todo,
                                                                        {{std::min(sweep_from_, sweep_to_),
                                                                          std::max(sweep_from_, sweep_to_)}});
      if (phase_ == Phase::holes) ++next_cell_;
    }
    return;
  }
  // A piece nobody knew of, on the way: follow it now.
  ++pieces_on_the_way_;
  probe_toward(contact, "search", false);
}

void LevelWalk::finish_trace() {
  FoundContour c;
  c.points = trace_->points();
  c.directions = trace_->directions();
  c.closed = trace_->closed();
  c.hole = trace_hole_;
  c.found_by = trace_found_by_;
  trace_.reset();
  if (c.found_by.rfind("prediction", 0) == 0) ++predicted_found_;
  else if (c.hole) ++holes_found_;
  else ++found_by_search_;
  if (lines_built_ && c.points.size() >= 3) cut_search_lines(c.points);
  found_.push_back(std::move(c));
}

// ---------------------------------------------------------------- predicted contours

std::optional<Step> LevelWalk::start_next_seek() {
  const double covered = growth() + o_.point_spacing;
  while (true) {
    // The seek in progress, else the next one nearest to where the walk is.
    if (!seeking_ || seeks_[*seeking_].done) {
      seeking_.reset();
      double best = std::numeric_limits<double>::infinity();
      const Point2 ref = reference();
      for (std::size_t i = 0; i < seeks_.size(); ++i) {
        if (seeks_[i].done) continue;
        for (const auto& p : seeks_[i].points)
          if (distance(p, ref) < best) best = distance(p, ref), seeking_ = i;
      }
      if (!seeking_) return std::nullopt;
      route_failures_ = 0;
    }
    Seek& seek = seeks_[*seeking_];
    // The points of the prediction no contour followed so far comes near.
    std::vector<std::size_t> open;
    for (std::size_t i = 0; i < seek.points.size(); ++i)
      if (!near_found(seek.points[i], covered)) open.push_back(i);
    if (open.empty() || seek.tries >= k_seek_tries) {
      if (!open.empty() && seek.points.size() == open.size()) ++predicted_missing_;
      seek.done = true;
      continue;
    }
    // Nearest open point to the walk; later tries go a third of the way round.
    const Point2 ref = reference();
    std::size_t pick = open.front();
    for (std::size_t i : open)
      if (distance(seek.points[i], ref) < distance(seek.points[pick], ref)) pick = i;
    if (seek.tries > 0) {
      const auto nearest = static_cast<std::size_t>(std::find(open.begin(), open.end(), pick) - open.begin());
      pick = open[(nearest + static_cast<std::size_t>(seek.tries) * open.size() / 3) % open.size()];
    }
    const Point2 q = seek.points[pick];
    const Point2 n = outward_normal(seek.points, pick, seek.hole);
    const Point2 far = q + (o_.approach + growth()) * n;
    const Point2 deep = q - (o_.search + growth()) * n;
    Step step;
    if (seek.hole) {
      // Into the hole from above at its centroid (or a point inside it by
      // the seek's normal), down a column known free when the map has one.
      Point2 c{0, 0};
      for (const auto& p : seek.points) c = c + p;
      c = (1.0 / static_cast<double>(seek.points.size())) * c;
      Point2 entry = inside(c, seek.points) ? c : far;
      if (!inside(entry, seek.points)) {
        ++seek.tries;
        continue;
      }
      const bool known = map().free_at(map().cell_of(entry), z_);
      const double gap = level_of(at_) - z_;
      const bool below = gap < 1e-3 && -gap <= 2.5 * o_.level_spacing + 1e-6;
      if (below && inside(plane(at_), seek.points) && clear(plane(at_), entry)) {
        // The stylus is in this hole on the level below (or on this one):
        // across to its middle there, and up.
        step.travel.push_back({o_.frame.to_machine(entry, level_of(at_)), Leg::Kind::guarded});
        step.travel.push_back({machine(entry), Leg::Kind::guarded, o_.stylus_radius});
      } else {
        step.travel = from_above(entry, known);
      }
      Vec3 end = machine(deep);
      if (!clip_to_envelope(o_.envelope, machine(entry), end)) {
        ++seek.tries;
        continue;
      }
      step.travel.push_back({end, Leg::Kind::guarded, backoff()});
    } else {
      Vec3 start = machine(far), end = machine(deep);
      if (!o_.envelope.contains(start)) {
        ++seek.tries;
        continue;
      }
      if (!clip_to_envelope(o_.envelope, start, end)) {
        ++seek.tries;
        continue;
      }
      step.travel = route(far);
      step.travel.push_back({end, Leg::Kind::guarded, backoff()});
    }
    action_ = Action::seek;
    step.purpose = "seek";
    route_legs_ = step.travel.size();
    return step;
  }
}

// ---------------------------------------------------------------- the search

void LevelWalk::build_search_lines() {
  lines_built_ = true;
  const double s = search_spacing();
  std::vector<std::vector<Point2>> areas;
  if (map().surveyed) {
    for (const auto& f : map().fences)
      if (f.certified) areas.push_back(f.polygon());
  }
  whole_region_ = areas.empty();
  if (whole_region_) {
    // The region, and a stylus radius and a little beyond where the
    // envelope allows: a piece touching the region's border is crossed too.
    const double e = o_.stylus_radius + 1;
    double u0 = o_.region_min[0] - e, v0 = o_.region_min[1] - e, u1 = o_.region_max[0] + e, v1 = o_.region_max[1] + e;
    auto fits = [&](double u, double v) { return o_.envelope.contains(machine({u, v})); };
    if (!fits(u0, o_.region_min[1])) u0 = o_.region_min[0];
    if (!fits(u1, o_.region_min[1])) u1 = o_.region_max[0];
    if (!fits(o_.region_min[0], v0)) v0 = o_.region_min[1];
    if (!fits(o_.region_min[0], v1)) v1 = o_.region_max[1];
    areas.push_back({{u0, v0}, {u1, v0}, {u1, v1}, {u0, v1}});
  }
  for (const auto& area : areas) {
    const auto box = reconstruct::bounding_box(area);
    for (double v = box.y0 + 0.5 * std::min(s, box.y1 - box.y0); v <= box.y1; v += s) {
      SearchLine line{{box.x0 - 1, v}, {box.x1 + 1, v}, {}};
      line.todo = inside_spans(line.a, line.b, area);
      // Inside the envelope only.
      std::vector<std::pair<double, double>> kept;
      const Point2 d = unit(line.b - line.a);
      for (auto [lo, hi] : line.todo) {
        while (lo < hi && !o_.envelope.contains(machine(line.a + lo * d))) lo += 0.5;
        while (hi > lo && !o_.envelope.contains(machine(line.a + hi * d))) hi -= 0.5;
        if (hi - lo > 1e-3) kept.emplace_back(lo, hi);
      }
      line.todo = kept;
      if (!line.todo.empty()) lines_.push_back(std::move(line));
    }
  }
  for (const auto& c : found_)
    if (c.points.size() >= 3) cut_search_lines(c.points);
}

void LevelWalk::cut_search_lines(const std::vector<Point2>& contour) {
  const double margin = o_.stylus_radius + 0.5;
  for (auto& line : lines_) {
    auto spans = inside_spans(line.a, line.b, contour);
    for (auto& [lo, hi] : spans) lo -= margin, hi += margin;
    line.todo = subtract(line.todo, spans);
  }
}

std::optional<Step> LevelWalk::start_next_sweep() {
  if (!lines_built_) build_search_lines();
  const Point2 ref = reference();
  double best = std::numeric_limits<double>::infinity();
  std::optional<std::size_t> line_index;
  double from = 0, to = 0;
  for (std::size_t i = 0; i < lines_.size(); ++i) {
    const auto& line = lines_[i];
    const Point2 d = unit(line.b - line.a);
    for (const auto& [lo, hi] : line.todo) {
      const double da = distance(ref, line.a + lo * d), db = distance(ref, line.a + hi * d);
      if (da < best) best = da, line_index = i, from = lo, to = hi;
      if (db < best) best = db, line_index = i, from = hi, to = lo;
    }
  }
  if (!line_index) return std::nullopt;
  const auto& line = lines_[*line_index];
  const Point2 d = unit(line.b - line.a);
  const Point2 start = line.a + from * d, end = line.a + to * d;
  sweep_line_ = *line_index;
  sweep_from_ = from;
  sweep_to_ = to;
  Step step;
  step.travel = route(start);
  step.travel.push_back({machine(end), Leg::Kind::guarded, backoff()});
  action_ = Action::sweep;
  step.purpose = "search";
  route_legs_ = step.travel.size();
  return step;
}

// ---------------------------------------------------------------- holes from above

void LevelWalk::build_cells() {
  cells_built_ = true;
  if (o_.min_feature <= 2 * o_.stylus_radius) return;  // no hole of that width lets the ball in
  // Which found contours are outer walls (an even number of others around them).
  for (std::size_t i = 0; i < found_.size(); ++i) {
    const auto& c = found_[i];
    if (c.hole || !c.closed || c.points.size() < 3) continue;
    int depth = 0;
    for (std::size_t j = 0; j < found_.size(); ++j)
      if (j != i && found_[j].points.size() >= 3 && inside(c.points.front(), found_[j].points)) ++depth;
    if (depth % 2 != 0) continue;
    const auto box = reconstruct::bounding_box(c.points);
    const auto lo = map().cell_of({box.x0, box.y0}), hi = map().cell_of({box.x1, box.y1});
    for (long j = lo.second; j <= hi.second; ++j) {
      // Rows alternate direction: a tour, not a raster's returns.
      const bool forward = (j - lo.second) % 2 == 0;
      for (long k = 0; k <= hi.first - lo.first; ++k) {
        const std::pair<long, long> cell{forward ? lo.first + k : hi.first - k, j};
        const Point2 centre = map().centre_of(cell);
        if (!inside(centre, c.points) || distance_to_polyline(centre, c.points, true) < 0.5 * o_.stylus_radius) continue;
        if (inside_found_hole(centre, o_.stylus_radius)) continue;
        // Known covered above this level: nothing to learn from above.
        if (const auto* column = map().column(cell); column && column->stopped && column->free_to > z_ + 1e-9) continue;
        cells_.push_back(cell);
      }
    }
  }
}

std::optional<Step> LevelWalk::start_next_descent() {
  if (!cells_built_) build_cells();
  while (next_cell_ < cells_.size()) {
    const auto cell = cells_[next_cell_];
    const Point2 centre = map().centre_of(cell);
    if (inside_found_hole(centre, o_.stylus_radius)) {  // a hole found meanwhile holds it
      ++next_cell_;
      continue;
    }
    const bool known_free = map().free_at(cell, z_);
    const Vec3 bottom = machine(centre);
    if (!o_.envelope.contains(bottom) || !o_.envelope.contains(above(centre))) {
      ++next_cell_;
      continue;
    }
    Step step;
    descent_from_clearance_ = true;
    if (known_free) {
      step.travel = from_above(centre, true);
    } else if (tour_level_ && route_failures_ == 0) {
      // From the last column, up it to a little above where the part
      // stopped it, across and down, all guarded (the column is known free
      // only as high as that descent began).
      const double hop = std::max(2 * map().cell(), 2 * o_.stylus_radius + 1);
      const double level = *tour_level_ + hop;
      Vec3 up = o_.frame.to_machine(plane(at_), level), over = o_.frame.to_machine(centre, level);
      if (up.z >= o_.clearance_z || over.z >= o_.clearance_z) {
        step.travel = from_above(centre, false);
      } else {
        step.travel.push_back({up, Leg::Kind::guarded, 0});
        step.travel.push_back({over, Leg::Kind::guarded, 0});
        step.travel.push_back({bottom, Leg::Kind::guarded, o_.stylus_radius});
        descent_from_clearance_ = false;
      }
    } else {
      step.travel = from_above(centre, false);
    }
    action_ = Action::descend;
    step.purpose = "holes";
    route_legs_ = step.travel.size();
    return step;
  }
  return std::nullopt;
}

// ---------------------------------------------------------------- report

nlohmann::json LevelWalk::search_report() const {
  std::size_t closed = 0;
  for (const auto& c : found_) closed += c.closed;
  return {{"searched", whole_region_ ? "region" : "fences"},
          {"predicted", predicted_},
          {"predicted_found", predicted_found_},
          {"predicted_missing", predicted_missing_},
          {"found_by_search", found_by_search_},
          {"holes_found_from_above", holes_found_},
          {"search_sweeps", sweeps_},
          {"search_mm", search_mm_},
          {"search_spacing_mm", search_spacing()},
          {"hole_columns_descended", descents_},
          {"unreachable_holes", unreachable_holes_},
          {"pieces_met_on_the_way", pieces_on_the_way_},
          {"touches_on_followed", touches_on_followed_.size()},
          {"blocked_routes", route_blocks_},
          {"contours", found_.size()},
          {"closed", closed}};
}

}  // namespace lamina::daemon
