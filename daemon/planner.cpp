#include "daemon/planner.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "drivers/errors.hpp"
#include "daemon/plane_geometry.hpp"

namespace lamina::daemon {

using namespace plane;

// Liang-Barsky.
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
  o.min_feature = config.scan.min_feature;
  o.level_spacing = config.scan.spacing.value_or(
      config.scan.levels && *config.scan.levels > 1 ? (config.scan.z_max - config.scan.z_min) / (*config.scan.levels - 1)
                                                    : config.scan.z_max - config.scan.z_min);
  return o;
}

// ---------------------------------------------------------------- radial

RadialSweep::RadialSweep(double z, WalkOptions options, Vec3 at, std::optional<Point2> centre)
    : z_(z), o_(std::move(options)), at_(at) {
  centre_ = centre.value_or(Point2{0.5 * (o_.region_min[0] + o_.region_max[0]), 0.5 * (o_.region_min[1] + o_.region_max[1])});
  radius_ = 0.5 * std::min(o_.region_max[0] - o_.region_min[0], o_.region_max[1] - o_.region_min[1]);
  const double circumference_estimate = 2 * std::numbers::pi * radius_ * 0.5;
  rays_ = std::clamp<std::size_t>(static_cast<std::size_t>(circumference_estimate / std::max(o_.point_spacing, 1e-3)),
                                  16, 4096);
}

std::optional<Step> RadialSweep::next() {
  while (next_ray_ < rays_) {
    const double a = 2 * std::numbers::pi * static_cast<double>(next_ray_) / static_cast<double>(rays_);
    const Point2 dir{std::cos(a), std::sin(a)};
    const Point2 start = centre_ + radius_ * dir;
    last_dir_ = -1.0 * dir;
    const Vec3 s = o_.frame.to_machine(start, z_);
    Vec3 t = o_.frame.to_machine(centre_, z_);
    const bool first = next_ray_ == 0;
    ++next_ray_;
    if (!o_.envelope.contains(s) || !clip_to_envelope(o_.envelope, s, t)) continue;
    Step step;
    step.purpose = "radial";
    if (first || !swept_) {
      // Up where the stylus stands, over, and down to the border from
      // above: the part is inside the region. Also after a ray whose way
      // to its start was blocked (a region that cuts the part): its start
      // was never swept, so the way back along it is not known to be free.
      Vec3 up = at_, above = s;
      up.z = above.z = o_.clearance_z;
      if (!o_.envelope.contains(above)) continue;
      // Up by a free way (back along the path it came, where straight up
      // meets an overhang of the part).
      if (at_.z < o_.clearance_z) step.travel.push_back({up, Leg::Kind::escape});
      step.travel.push_back({above, Leg::Kind::guarded});
    } else {
      // Back out along the last ray (the probe swept it), then along the
      // border to this ray's start.
      step.travel.push_back({last_start_, Leg::Kind::plain});
    }
    step.travel.push_back({s, Leg::Kind::guarded});
    last_start_ = s;
    step.probe = t;
    step.direction = last_dir_;
    return step;
  }
  return std::nullopt;
}

bool RadialSweep::report(const StepReport& outcome) {
  at_ = outcome.at;
  swept_ = outcome.kind == StepReport::Kind::touched || outcome.kind == StepReport::Kind::missed;
  if (outcome.kind != StepReport::Kind::touched) return false;
  hits_.push_back({outcome.contact, o_.frame.to_machine(last_dir_, 0)});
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
