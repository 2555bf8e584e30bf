#include "daemon/stylus_motion.hpp"

#include <cmath>

#include "drivers/sync.hpp"

namespace lamina::daemon {

using drivers::ProbeOutcome;
using drivers::Result;
using drivers::Vec3;

namespace {

constexpr double k_same = 0.01;  // mm: positions closer than this are one (controllers report to 1 um)

double horizontal_distance(const Vec3& a, const Vec3& b) { return std::hypot(a.x - b.x, a.y - b.y); }

}  // namespace

StylusMotion::StylusMotion(drivers::Device& device, double clearance_z, double travel_feed_mm_per_min)
    : device_(device), clearance_z_(clearance_z), travel_feed_(travel_feed_mm_per_min) {}

void StylusMotion::reached(const Vec3& p) {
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

Result<Vec3> StylusMotion::move(const Vec3& to) {
  auto r = drivers::wait<Vec3>([&](auto handler) { device_.move_to(to, travel_feed_, handler); });
  if (r) {
    saw(*r);
    reached(*r);
  }
  return r;
}

Result<ProbeOutcome> StylusMotion::probe(const Vec3& to, double feed_mm_per_min) {
  auto r = drivers::wait<ProbeOutcome>([&](auto handler) { device_.probe(to, feed_mm_per_min, handler); });
  if (r) saw(r->position);
  if (r && !r->touched) reached(r->position);
  return r;
}

Result<ProbeOutcome> StylusMotion::guarded(const Vec3& to, double feed_mm_per_min) {
  ++guarded_;
  if (trail_.empty()) {  // where the scan began: ask, so a touch can back off to it
    auto status = drivers::wait<drivers::DeviceStatus>([&](auto handler) { device_.query_status(handler); });
    if (!status) return status.error();
    saw(status->position);
    reached(status->position);
  }
  const Vec3 from = trail_.back();
  auto r = probe(to, feed_mm_per_min);
  if (r && r->touched) {
    // Back where the move started: that much of the segment was free.
    if (auto back = move(from); !back) return back.error();
  }
  return r;
}

Result<void> StylusMotion::rise(double z) {
  auto status = drivers::wait<drivers::DeviceStatus>([&](auto handler) { device_.query_status(handler); });
  if (!status) return status.error();
  const Vec3 p = status->position;
  saw(p);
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
  for (const auto& p : way) {
    auto r = drivers::wait<Vec3>([&](auto handler) { device_.move_to(p, travel_feed_, handler); });
    if (!r) return r.error();
    saw(*r);
  }
  trail_.assign(1, way.back());
  return {};
}

}  // namespace lamina::daemon
