#include "daemon/stylus_motion.hpp"

#include <chrono>
#include <cmath>

#include "drivers/sync.hpp"

namespace lamina::daemon {

using drivers::ProbeOutcome;
using drivers::Result;
using drivers::Vec3;

namespace {

constexpr double k_same = 0.01;  // mm: trail positions closer than this are one (controllers report to 1 um)
/// mm: a target nearer than this to where the stylus stands is no move at
/// all (GRBL prints 3 decimals; a probe to its own position is error:33).
constexpr double k_no_motion = 1e-3;

double horizontal_distance(const Vec3& a, const Vec3& b) { return std::hypot(a.x - b.x, a.y - b.y); }
double distance(const Vec3& a, const Vec3& b) { return std::hypot(a.x - b.x, a.y - b.y, a.z - b.z); }

double wall_clock_s() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

}  // namespace

MachineClock::MachineClock(drivers::Device& device) : device_(device) {
  own_ = drivers::wait<double>([&](auto handler) { device_.machine_time(handler); }).ok();
}

double MachineClock::now() {
  if (own_) {
    if (auto t = drivers::wait<double>([&](auto handler) { device_.machine_time(handler); })) return *t;
  }
  return wall_clock_s();
}

bool is_refusal(const drivers::Error& error) noexcept {
  using drivers::DeviceError;
  return error.code == DeviceError::probe_in_contact || error.code == DeviceError::outside_envelope ||
         error.code == DeviceError::rejected || error.code == DeviceError::alarm;
}

StylusMotion::StylusMotion(drivers::Device& device, double clearance_z, double travel_feed_mm_per_min,
                           MachineClock* clock, ProbingStats* stats)
    : device_(device), clearance_z_(clearance_z), travel_feed_(travel_feed_mm_per_min), clock_(clock), stats_(stats) {}

void StylusMotion::count(MotionKind kind, double seconds) {
  if (stats_ && seconds > 0) (*stats_)[kind] += seconds;
}

void StylusMotion::refused(const drivers::Error& error) {
  if (!is_refusal(error)) return;
  if (stats_) ++stats_->refused_moves;
  if (refusal_observer_) refusal_observer_(error.message);
}

template <class Op>
auto StylusMotion::metered(MotionKind kind, Op op) -> decltype(op()) {
  const double start = clock_ ? clock_->now() : 0;
  auto result = op();
  if (clock_) count(kind, clock_->now() - start);
  if (!result) {
    refused(result.error());
    known_ = false;  // the machine says where it is on the next position()
  }
  return result;
}

bool StylusMotion::same(const Vec3& a, const Vec3& b) const { return distance(a, b) < k_no_motion; }

MotionKind StylusMotion::kind_of(const Vec3& from, const Vec3& to) const {
  return horizontal_distance(from, to) < 1e-6 ? MotionKind::vertical : MotionKind::travel;
}

void StylusMotion::reached(const Vec3& p) {
  at_ = p;
  known_ = true;
  if (p.z >= clearance_z_ - k_same) {
    trail_.assign(1, p);
  } else if (trail_.empty() || horizontal_distance(trail_.back(), p) > 1e-6 || std::abs(trail_.back().z - p.z) > 1e-6) {
    trail_.push_back(p);
  }
}

bool StylusMotion::in_descent_column(const Vec3& p) const {
  // The stylus came down from trail_[0] through trail_[1..k] straight below
  // it: anywhere in that column, up is free.
  if (trail_.empty()) return true;  // where the scan began: nothing says otherwise
  if (horizontal_distance(trail_[0], p) > k_same) return false;
  double lowest = trail_[0].z;
  for (std::size_t i = 1; i < trail_.size() && horizontal_distance(trail_[0], trail_[i]) <= k_same; ++i)
    lowest = std::min(lowest, trail_[i].z);
  return p.z >= lowest - k_same;
}

Result<Vec3> StylusMotion::position() {
  if (known_) return at_;
  auto status = drivers::wait<drivers::DeviceStatus>([&](auto handler) { device_.query_status(handler); });
  if (!status) return status.error();
  saw(status->position);
  at_ = status->position;
  known_ = true;
  if (trail_.empty()) reached(status->position);
  return at_;
}

Result<Vec3> StylusMotion::move(const Vec3& to) {
  auto from = position();
  if (!from) return from.error();
  if (same(*from, to)) {
    if (stats_ && !(*from == to)) ++stats_->degenerate_skipped;
    return *from;
  }
  auto r = metered(kind_of(*from, to), [&] {
    return drivers::wait<Vec3>([&](auto handler) { device_.move_to(to, travel_feed_, handler); });
  });
  if (r) {
    saw(*r);
    reached(*r);
  }
  return r;
}

Result<ProbeOutcome> StylusMotion::probe(const Vec3& to, double feed_mm_per_min) {
  auto from = position();
  if (!from) return from.error();
  if (same(*from, to)) {  // nothing to probe: a planner's slip, never sent
    if (stats_) ++stats_->degenerate_skipped;
    return ProbeOutcome{false, *from};
  }
  const double start = clock_ ? clock_->now() : 0;
  auto r = drivers::wait<ProbeOutcome>([&](auto handler) { device_.probe(to, feed_mm_per_min, handler); });
  if (clock_) count(r && r->touched ? MotionKind::probing : MotionKind::misses, clock_->now() - start);
  if (!r) {
    refused(r.error());
    known_ = false;
    return r;
  }
  if (stats_) {
    ++stats_->probe_moves;
    ++(r->touched ? stats_->touches : stats_->misses);
  }
  saw(r->position);
  if (!r->touched) {
    reached(r->position);
  } else {
    at_ = r->position;  // in contact: not on the trail
    known_ = true;
  }
  return r;
}

Result<ProbeOutcome> StylusMotion::guarded(const Vec3& to, double feed_mm_per_min, double backoff) {
  auto start_at = position();
  if (!start_at) return start_at.error();
  if (trail_.empty()) reached(*start_at);  // where the scan began: a touch backs off to it
  const Vec3 from = *start_at;
  if (same(from, to)) {
    if (stats_ && !(from == to)) ++stats_->degenerate_skipped;
    return ProbeOutcome{false, from};
  }
  ++guarded_;
  auto r = metered(kind_of(from, to), [&] {
    return drivers::wait<ProbeOutcome>([&](auto handler) { device_.probe(to, feed_mm_per_min, handler); });
  });
  if (!r) return r;
  saw(r->position);
  if (r->touched) {
    if (stats_) ++stats_->guarded_stops;
    at_ = r->position;
    known_ = true;
    // Back along the move (that much of the segment was free): by
    // `backoff`, or to where it started.
    Vec3 back_to = from;
    const double travelled = distance(from, r->position);
    if (backoff > 0 && backoff < travelled) {
      const double t = backoff / travelled;
      back_to = {r->position.x + t * (from.x - r->position.x), r->position.y + t * (from.y - r->position.y),
                 r->position.z + t * (from.z - r->position.z)};
    }
    if (auto back = move(back_to); !back) return back.error();
  } else {
    reached(r->position);
  }
  return r;
}

Result<Vec3> StylusMotion::step_back() {
  known_ = false;
  auto at = position();
  if (!at) return at;
  if (trail_.empty()) return at;
  Vec3 to = trail_.back();
  if (same(*at, to)) {
    if (trail_.size() < 2) return at;
    trail_.pop_back();
    to = trail_.back();
  }
  return move(to);
}

Result<Vec3> StylusMotion::home() {
  auto r = metered(MotionKind::homing, [&] { return drivers::wait<Vec3>([&](auto handler) { device_.home(handler); }); });
  trail_.clear();
  known_ = false;
  if (r) {
    saw(*r);
    reached(*r);
  }
  return r;
}

Result<void> StylusMotion::rise(double z) {
  known_ = false;  // ask: a rise is where the stylus's whereabouts matter most
  auto at = position();
  if (!at) return at.error();
  const Vec3 p = *at;
  if (p.z >= z - 1e-6) return {};
  if (trail_.empty()) reached(p);
  Vec3 up = p;
  up.z = z;
  if (in_descent_column(p)) {
    auto r = move(up);
    if (r) return {};
    if (r.error().code != drivers::DeviceError::probe_in_contact) return r.error();
    // Refused (a simulator that knows the part): take the trail instead.
  } else {
    auto r = guarded(up, travel_feed_);
    if (!r) return r.error();
    if (!r->touched) return {};
  }
  if (auto back = retrace(); !back) return back;
  if (!trail_.empty() && trail_[0].z < z - 1e-6) {
    Vec3 top = trail_[0];
    top.z = z;
    if (auto r = move(top); !r) return r.error();
  }
  return {};
}

Result<void> StylusMotion::retrace() {
  ++retraces_;
  if (trail_.size() < 2) return {};
  // Walk back from the newest position; each step is a segment travelled.
  const std::vector<Vec3> way(trail_.rbegin() + 1, trail_.rend());
  Vec3 from = trail_.back();
  for (const auto& p : way) {
    if (same(from, p)) continue;
    auto r = metered(kind_of(from, p), [&] {
      return drivers::wait<Vec3>([&](auto handler) { device_.move_to(p, travel_feed_, handler); });
    });
    if (!r) return r.error();
    saw(*r);
    at_ = *r;
    known_ = true;
    from = *r;
  }
  trail_.assign(1, way.back());
  return {};
}

}  // namespace lamina::daemon
