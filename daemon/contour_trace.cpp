#include "daemon/contour_trace.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "daemon/plane_geometry.hpp"

namespace lamina::daemon {

using namespace plane;

namespace {

constexpr double k_turn = std::numbers::pi / 6;  // radians a miss or a block turns the next step
constexpr int k_max_misses = 6;                 // in a row: the contour ends here (an open contour)
constexpr int k_max_blocks = 8;

}  // namespace

ContourTrace::ContourTrace(const WalkOptions& options, double z, Point2 first, Point2 direction, Point2 at, bool coarse)
    : o_(options), z_(z), coarse_(coarse), at_(at) {
  direction = unit(direction);
  points_.push_back(first);
  directions_.push_back(direction);
  // The probe that found it went toward the material: the surface faces
  // back along it, and travel keeps the material on the left.
  tangent_ = {direction.y, -direction.x};
  step_ = coarse_ ? max_step() : o_.point_spacing;
  approach_ = o_.approach;
  const double w = o_.region_max[0] - o_.region_min[0], h = o_.region_max[1] - o_.region_min[1];
  max_points_ = static_cast<std::size_t>(4 * (w + h) / std::max(min_step(), 1e-3)) + 64;
}

ContourTrace::Prediction ContourTrace::predict() const {
  const double s = step_;
  const Point2 chord = rotate(tangent_, 0.5 * curvature_ * s + turn_);
  const Point2 tangent_there = rotate(tangent_, curvature_ * s + turn_);
  return {points_.back() + s * chord, {tangent_there.y, -tangent_there.x}};
}

std::optional<Step> ContourTrace::next() {
  while (!done_) {
    if (points_.size() >= max_points_) {
      give_up();
      break;
    }
    const double backoff = std::max(floor_approach(), 0.25 * o_.point_spacing);
    if (contact_) {
      // A hop met the part short of its end: probe toward that contact from
      // where the hop backed off (along the hop: free).
      const Point2 c = *contact_;
      contact_.reset();
      Point2 d = c - at_;
      if (norm(d) < 1e-3) d = pending_ ? -1.0 * pending_->normal : -1.0 * Point2{tangent_.y, -tangent_.x};
      d = unit(d);
      Vec3 target = machine(c + o_.search * d);
      if (!clip_to_envelope(o_.envelope, machine(at_), target)) {
        give_up();
        break;
      }
      ++steps_;
      pending_.reset();
      pending_direction_ = d;
      Step step;
      step.purpose = coarse_ ? "survey" : "follow";
      step.probe = target;
      step.direction = d;
      step.approach = distance(c, at_);
      return step;
    }
    const Prediction p = predict();
    const Point2 start = p.point + approach_ * p.normal;
    const Point2 end = p.point - o_.search * p.normal;
    const Vec3 s = machine(start);
    Vec3 t = machine(end);
    if (!o_.envelope.contains(s) || !clip_to_envelope(o_.envelope, s, t)) {
      // The step would leave the envelope: as a miss, turn toward the material.
      if (++misses_ > k_max_misses) {
        give_up();
        break;
      }
      turn_toward_material();
      continue;
    }
    ++steps_;
    pending_ = p;
    pending_direction_ = -1.0 * p.normal;
    Step step;
    step.purpose = coarse_ ? "survey" : "follow";
    step.travel.push_back({s, Leg::Kind::guarded, backoff});
    if (coarse_) {
      step.travel.push_back({t, Leg::Kind::guarded, backoff});
    } else {
      step.probe = t;
      step.direction = pending_direction_;
      step.approach = approach_;
    }
    return step;
  }
  return std::nullopt;
}

void ContourTrace::turn_toward_material() {
  turn_ += k_turn;
  step_ = std::max(min_step(), 0.5 * step_);
  approach_ = o_.approach;
  errors_.clear();
}

bool ContourTrace::report(const StepReport& outcome) {
  if (done_) return false;
  at_ = plane(outcome.at);
  switch (outcome.kind) {
    case StepReport::Kind::touched: {
      const auto predicted = pending_;
      pending_.reset();
      return accept(plane(outcome.contact), pending_direction_, predicted);
    }
    case StepReport::Kind::blocked: {
      const Point2 c = plane(outcome.contact);
      if (coarse_) {
        // The contact is the point (the outline is all a coarse trace wants).
        const auto predicted = outcome.leg == 1 ? pending_ : std::nullopt;
        const Point2 d = unit(c - at_);
        pending_.reset();
        return accept(c, d, predicted);
      }
      ++hop_stops_;
      if (++blocks_ > k_max_blocks) {
        give_up();
        return false;
      }
      if (pending_ && !narrowed_) {
        // Met well out from the predicted point: the far wall of a slot
        // narrower than the approach. Start nearer, halfway to it.
        const double room = dot(c - pending_->point, pending_->normal);
        if (room > 0.25 * approach_ && room > 0.05 * o_.point_spacing) {
          approach_ = 0.5 * room;
          narrowed_ = true;
          pending_.reset();
          return false;
        }
      }
      // The wall itself reaches out here: probe toward where the hop met it.
      contact_ = c;
      narrowed_ = false;
      approach_ = o_.approach;
      errors_.clear();
      return false;
    }
    case StepReport::Kind::refused: {
      pending_.reset();
      if (++blocks_ > 3) {
        give_up();
        return false;
      }
      turn_ -= k_turn;
      step_ = std::max(min_step(), 0.5 * step_);
      approach_ = o_.approach;
      return false;
    }
    case StepReport::Kind::missed:
    case StepReport::Kind::done: {
      pending_.reset();
      ++misses_total_;
      if (++misses_ > k_max_misses) {
        give_up();
        return false;
      }
      turn_toward_material();
      return false;
    }
  }
  return false;
}

bool ContourTrace::accept(Point2 hit, Point2 direction, std::optional<Prediction> predicted) {
  const Point2 previous = points_.back();
  const double moved = distance(hit, previous);
  if (moved < 0.25 * min_step()) {  // no progress: as a miss, turn
    if (++misses_ > k_max_misses) give_up();
    else turn_toward_material();
    return false;
  }
  // Closed? The first point lies on the step just made, or the step ends
  // by one of the first few (a corner where the contour began). Only once
  // the trace has gone away from its start, or round: a contour less than
  // two spacings across (a small hole, a thin pin, the tip of a branch)
  // never gets that far from its first point, and its trace went round and
  // round, a loop of laps that crosses itself at every one.
  const Point2 chord = unit(hit - previous);
  const double turned = points_.size() >= 2 ? turned_ + std::atan2(cross(chord_, chord), dot(chord_, chord)) : 0;
  const bool round = std::abs(turned) > 1.5 * std::numbers::pi;
  if (points_.size() >= 4 && ((travelled_ > 3 * o_.point_spacing && farthest_ > 2 * o_.point_spacing) || round)) {
    bool back = distance_to_segment(points_.front(), previous, hit) < 0.6 * o_.point_spacing;
    for (std::size_t i = 0; i < std::min<std::size_t>(3, points_.size() / 4) && !back; ++i)
      back = distance(hit, points_[i]) < 0.75 * o_.point_spacing;
    if (back) {
      closed_ = done_ = true;
      return false;
    }
  }
  travelled_ += moved;
  turned_ = turned;
  chord_ = chord;
  farthest_ = std::max(farthest_, distance(hit, points_.front()));
  if (points_.size() >= 2) {
    const double angle = std::atan2(cross(tangent_, chord), dot(tangent_, chord));
    // tangent_ is the tangent at `previous`: the chord turns by half the
    // angle a circle turns over it. A corner is no curve to continue: only
    // a gentle, steady bend is carried into the next prediction.
    const double kappa = 2 * angle / moved;
    const bool gentle = std::abs(kappa) * std::max(moved, step_) < 0.5;
    const bool steady = std::abs(kappa - last_kappa_) < 0.5 * std::max(std::abs(kappa), std::abs(last_kappa_)) + 0.01;
    last_kappa_ = gentle ? kappa : 0;
    curvature_ = gentle && steady ? 0.5 * (kappa + last_kappa_) : 0;
  } else {
    curvature_ = last_kappa_ = 0;
  }
  tangent_ = rotate(chord, 0.5 * curvature_ * moved);
  if (predicted) {
    errors_.push_back(std::abs(dot(hit - predicted->point, predicted->normal)));
    while (errors_.size() > 4) errors_.pop_front();
    const double wanted = errors_.size() >= 2 ? std::clamp(3 * *std::max_element(errors_.begin(), errors_.end()) +
                                                               floor_approach(),
                                                           floor_approach(), o_.approach)
                                              : o_.approach;
    // Out of a slot the approach grows back by steps, not at once.
    approach_ = narrowed_ ? std::min(wanted, 1.5 * approach_) : wanted;
    if (approach_ >= wanted) narrowed_ = false;
  } else {
    approach_ = o_.approach;
    errors_.clear();
  }
  if (coarse_) {
    step_ = max_step();
  } else if (o_.curvature_spacing) {
    // Chord of sagitta 0.1 point_spacing on a circle of this curvature.
    const double k = std::abs(curvature_);
    const double chord_length = k > 1e-9 ? std::sqrt(8 * 0.1 * o_.point_spacing / k) : max_step();
    step_ = std::clamp(chord_length, min_step(), max_step());
  } else {
    step_ = o_.point_spacing;
  }
  turn_ = 0;
  misses_ = blocks_ = 0;
  points_.push_back(hit);
  directions_.push_back(unit(direction));
  return true;
}

}  // namespace lamina::daemon
