#include "sim/machine.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>
#include <optional>
#include <bit>
#include <random>
#include <unordered_map>

#include "drivers/errors.hpp"
#include "sim/part.hpp"

namespace lamina::sim {

namespace {

Vec3 add(Vec3 a, Vec3 b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
Vec3 sub(Vec3 a, Vec3 b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
Vec3 mul(double s, Vec3 a) { return {s * a.x, s * a.y, s * a.z}; }
double norm(Vec3 a) { return std::sqrt(a.x * a.x + a.y * a.y + a.z * a.z); }

std::string format_point(Vec3 p) {
  char buffer[96];
  std::snprintf(buffer, sizeof buffer, "(%.4f, %.4f, %.4f)", p.x, p.y, p.z);
  return buffer;
}

/// Trapezoidal (or triangular, when too short to reach the feed) velocity
/// profile from rest to rest over a straight line.
struct Profile {
  double length = 0, speed = 0, acceleration = 0;
  double accel_time = 0, accel_distance = 0, cruise_time = 0, total_time = 0;

  Profile(double length_mm, double speed_mm_per_s, double acceleration_mm_per_s2)
      : length(length_mm), speed(speed_mm_per_s), acceleration(acceleration_mm_per_s2) {
    if (length <= 0 || speed <= 0) return;
    if (!(acceleration > 0) || !std::isfinite(acceleration)) {
      acceleration = 0;
      cruise_time = total_time = length / speed;
      return;
    }
    accel_distance = speed * speed / (2 * acceleration);
    if (2 * accel_distance >= length) {  // triangular: never reaches the feed
      accel_distance = length / 2;
      speed = std::sqrt(acceleration * length);
      accel_time = speed / acceleration;
      cruise_time = 0;
    } else {
      accel_time = speed / acceleration;
      cruise_time = (length - 2 * accel_distance) / speed;
    }
    total_time = 2 * accel_time + cruise_time;
  }

  double distance_at(double t) const {
    if (t <= 0) return 0;
    if (t >= total_time) return length;
    if (acceleration == 0) return speed * t;
    if (t < accel_time) return 0.5 * acceleration * t * t;
    if (t < accel_time + cruise_time) return accel_distance + speed * (t - accel_time);
    const double left = total_time - t;
    return length - 0.5 * acceleration * left * left;
  }

  double time_at(double s) const {
    if (s <= 0) return 0;
    if (s >= length) return total_time;
    if (acceleration == 0) return s / speed;
    if (s < accel_distance) return std::sqrt(2 * s / acceleration);
    if (s <= length - accel_distance) return accel_time + (s - accel_distance) / speed;
    return total_time - std::sqrt(2 * (length - s) / acceleration);
  }
};

/// Portable random numbers: mt19937_64 is specified bit for bit by the
/// standard; the distributions are not, so they are written out here.
class Random {
public:
  explicit Random(std::uint64_t seed) : engine_(seed) {}
  /// Uniform in [0, 1).
  double uniform() { return static_cast<double>(engine_() >> 11) * 0x1p-53; }
  /// Two independent standard normals (Box-Muller).
  std::pair<double, double> normal_pair() {
    const double u1 = (static_cast<double>(engine_() >> 11) + 1.0) * 0x1p-53;  // (0, 1]
    const double u2 = uniform();
    const double radius = std::sqrt(-2.0 * std::log(u1));
    const double angle = 2.0 * std::numbers::pi * u2;
    return {radius * std::cos(angle), radius * std::sin(angle)};
  }

private:
  std::mt19937_64 engine_;
};

}  // namespace

Vec3 Motion::at(double t_s) const {
  const Vec3 planned = sub(planned_end, start);
  const double planned_length = norm(planned);
  const double stop_length = norm(sub(end, start));
  if (planned_length == 0 || t_s >= duration_s) return t_s <= 0 ? start : end;
  if (t_s <= 0) return start;
  const Profile profile(planned_length, cruise_mm_per_s, acceleration_mm_per_s2);
  const double s = std::min(profile.distance_at(t_s), stop_length);
  return add(start, mul(s / planned_length, planned));
}

struct Machine::Impl {
  std::shared_ptr<const Part> part;
  MachineOptions options;
  Vec3 position;
  bool homed = false;
  double time_s = 0;
  std::uint64_t refused = 0;
  bool known_free = false;  ///< the ball is known not to touch or sit inside the part
  /// The path of the last probe move up to where it stopped, already swept
  /// and found free: a retract back along it needs no new sweep.
  std::optional<std::pair<Vec3, Vec3>> free_path;

  /// True when the move from `position` to `target` runs back along free_path.
  bool retracts_along_free_path(Vec3 target) const {
    if (!free_path || !(position == free_path->second)) return false;
    const Vec3 back = sub(free_path->first, position), move = sub(target, position);
    const double back_length = norm(back), move_length = norm(move);
    if (back_length == 0 || move_length > back_length) return false;
    const Vec3 c{back.y * move.z - back.z * move.y, back.z * move.x - back.x * move.z, back.x * move.y - back.y * move.x};
    const double lateral = norm(c) / back_length;  // distance of the target from the free line
    const double along = back.x * move.x + back.y * move.y + back.z * move.z;
    return along >= 0 && lateral <= 1e-9;
  }
  /// The draws of one probe move come from the seed, the move itself (start
  /// and target, bit for bit) and how often this same move was made before:
  /// the same move gives the same hit whatever came before it, so a scan
  /// that restarts and re-probes a level gets the hits an uninterrupted one
  /// got, while probing one point again still sees fresh noise.
  Random random_for_probe(Vec3 target) {
    std::uint64_t key = splitmix(options.seed);
    for (double c : {position.x, position.y, position.z, target.x, target.y, target.z})
      key = splitmix(key ^ std::bit_cast<std::uint64_t>(c));
    const std::uint32_t repeat = probe_repeats[key]++;
    return Random(splitmix(key ^ repeat));
  }
  static std::uint64_t splitmix(std::uint64_t x) {
    x += 0x9e3779b97f4a7c15ULL;
    x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
    x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
    return x ^ (x >> 31);
  }
  std::unordered_map<std::uint64_t, std::uint32_t> probe_repeats;

  Impl(std::shared_ptr<const Part> p, MachineOptions o)
      : part(std::move(p)), options(std::move(o)), position(options.home_position) {}

  double clamp_feed(double feed_mm_per_min) const {
    return std::min(feed_mm_per_min, options.max_feed_mm_per_min) / 60.0;
  }

  drivers::Result<void> check_command(Vec3 target, double feed_mm_per_min) const {
    if (options.require_homing && !homed)
      return drivers::make_error(drivers::DeviceError::not_homed, "the machine is not homed: run the homing cycle first");
    if (!(feed_mm_per_min > 0) || !std::isfinite(feed_mm_per_min))
      return drivers::make_error(drivers::DeviceError::rejected, "the feed must be a positive number of mm/min");
    return options.envelope.check(target);
  }

  /// Ok when the ball neither touches nor sits inside the part.
  drivers::Result<void> check_start_clear() {
    if (!part) return {};
    const double r = options.stylus_radius_mm;
    if (part->probe_tree().overlaps(position, r - options.contact_tolerance_mm)) {
      known_free = false;
      return drivers::make_error(drivers::DeviceError::probe_in_contact,
                                 "the stylus ball at " + format_point(position) +
                                     " is in contact with the part: move it clear first");
    }
    if (!known_free) {
      if (part->inside(position))
        return drivers::make_error(drivers::DeviceError::probe_in_contact,
                                   "the stylus ball at " + format_point(position) +
                                       " is inside the material: move it out first");
      known_free = true;
    }
    return {};
  }

  /// The vertical shaft above the ball, swept from `from` to `to`, must stay clear of the part.
  drivers::Result<void> check_shaft(Vec3 from, Vec3 to) const {
    if (!part || !options.check_shaft) return {};
    const Vec3 base{0, 0, options.stylus_radius_mm};
    const Vec3 top{0, 0, options.stylus_radius_mm + options.shaft_length_mm};
    const Vec3 s0 = add(from, base), s1 = add(from, top), e0 = add(to, base), e1 = add(to, top);
    bool hit = false;
    if (from.x == to.x && from.y == to.y) {
      hit = part->intersects_segment(Vec3{from.x, from.y, std::min(s0.z, e0.z)}, Vec3{from.x, from.y, std::max(s1.z, e1.z)});
    } else {
      hit = part->intersects_triangle(s0, e0, e1) || part->intersects_triangle(s0, e1, s1);
    }
    if (hit)
      return drivers::make_error(drivers::DeviceError::rejected,
                                 "the vertical stylus shaft would hit the part on the way from " + format_point(from) +
                                     " to " + format_point(to) + ": a 3-axis machine cannot reach there");
    return {};
  }

  Motion plan(Vec3 target, double speed_mm_per_s, Vec3 stop) const {
    Motion motion;
    motion.start = position;
    motion.end = stop;
    motion.planned_end = target;
    motion.cruise_mm_per_s = speed_mm_per_s;
    motion.acceleration_mm_per_s2 = options.acceleration_mm_per_s2;
    const Profile profile(norm(sub(target, position)), speed_mm_per_s, options.acceleration_mm_per_s2);
    motion.duration_s = profile.time_at(norm(sub(stop, position)));
    return motion;
  }

  void commit(const Motion& motion) {
    position = motion.end;
    time_s += motion.duration_s;
    free_path.reset();
  }
};

Machine::Machine(std::shared_ptr<const Part> part, MachineOptions options)
    : impl_(std::make_unique<Impl>(std::move(part), std::move(options))) {}
Machine::~Machine() = default;

const MachineOptions& Machine::options() const noexcept { return impl_->options; }
Vec3 Machine::position() const noexcept { return impl_->position; }
bool Machine::homed() const noexcept { return impl_->homed; }
double Machine::machine_time_s() const noexcept { return impl_->time_s; }
std::uint64_t Machine::refused_moves() const noexcept { return impl_->refused; }
void Machine::count_refused() noexcept { ++impl_->refused; }

void Machine::spend_time(double seconds) noexcept {
  if (seconds > 0) impl_->time_s += seconds;
}
const std::shared_ptr<const Part>& Machine::part() const noexcept { return impl_->part; }

double Machine::move_time_s(double length_mm, double feed_mm_per_min) const noexcept {
  return Profile(length_mm, impl_->clamp_feed(feed_mm_per_min), impl_->options.acceleration_mm_per_s2).total_time;
}

drivers::Result<Motion> Machine::home() {
  const Vec3 target = impl_->options.home_position;
  Motion motion = impl_->plan(target, impl_->options.rapid_feed_mm_per_min / 60.0, target);
  impl_->commit(motion);
  impl_->homed = true;
  impl_->known_free = false;
  return motion;
}

drivers::Result<Motion> Machine::move(Vec3 target, double feed_mm_per_min) {
  auto motion = move_checked(target, feed_mm_per_min);
  if (!motion) ++impl_->refused;
  return motion;
}

drivers::Result<Motion> Machine::probe(Vec3 target, double feed_mm_per_min) {
  auto motion = probe_checked(target, feed_mm_per_min);
  if (!motion) ++impl_->refused;
  return motion;
}

drivers::Result<Motion> Machine::move_checked(Vec3 target, double feed_mm_per_min) {
  if (auto ok = impl_->check_command(target, feed_mm_per_min); !ok) return ok.error();
  const double speed = impl_->clamp_feed(feed_mm_per_min);
  if (target == impl_->position) return impl_->plan(target, speed, target);
  // A ball already in the material (set_position, a missed-touch fault) may
  // be driven out: there is nothing left to protect.
  const bool start_clear = impl_->check_start_clear().ok();
  if (start_clear && impl_->part && !impl_->retracts_along_free_path(target)) {
    if (auto contact = impl_->part->probe_tree().first_contact(impl_->position, target, impl_->options.stylus_radius_mm))
      return drivers::make_error(drivers::DeviceError::probe_in_contact,
                                 "a move to " + format_point(target) + " would drive the stylus ball into the part at " +
                                     format_point(contact->centre) + ": use a probe move, or go around");
    if (auto ok = impl_->check_shaft(impl_->position, target); !ok) return ok.error();
  }
  Motion motion = impl_->plan(target, speed, target);
  impl_->commit(motion);
  if (!start_clear) impl_->known_free = false;
  return motion;
}

drivers::Result<Motion> Machine::probe_checked(Vec3 target, double feed_mm_per_min) {
  Impl& m = *impl_;
  if (auto ok = m.check_command(target, feed_mm_per_min); !ok) return ok.error();
  if (auto ok = m.check_start_clear(); !ok) return ok.error();
  const double speed = m.clamp_feed(feed_mm_per_min);
  const Vec3 path = sub(target, m.position);
  const double length = norm(path);
  std::optional<SweepContact> contact;
  if (m.part && length > 0) contact = m.part->probe_tree().first_contact(m.position, target, m.options.stylus_radius_mm);
  if (contact && contact->t * length <= m.options.contact_tolerance_mm)
    return drivers::make_error(drivers::DeviceError::probe_in_contact,
                               "the probe move starts in contact with the part at " + format_point(m.position) +
                                   ": retract before probing again");
  const Vec3 stop_if_touched = contact ? contact->centre : target;
  if (auto ok = m.check_shaft(m.position, stop_if_touched); !ok) return ok.error();

  // A fixed number of draws per probe move, so a seed gives the same hits
  // whatever the options.
  Random random = m.random_for_probe(target);
  const double u_false = random.uniform();
  const double u_false_at = random.uniform();
  const double u_miss = random.uniform();
  const auto [n1, n2] = random.normal_pair();
  const auto [n3, n4] = random.normal_pair();
  (void)n4;

  const Vec3 direction = length > 0 ? mul(1.0 / length, path) : Vec3{0, 0, 0};
  Motion motion;
  bool touched = false;
  Vec3 trigger_centre{};
  const double reach = contact ? contact->t : 1.0;  // fraction of the path free of the part
  if (length > 0 && u_false < m.options.false_touch_probability) {
    trigger_centre = add(m.position, mul(reach * u_false_at, path));
    motion = m.plan(target, speed, trigger_centre);
    motion.false_touch = true;
    touched = true;
  } else if (contact && u_miss < m.options.missed_touch_probability) {
    motion = m.plan(target, speed, target);  // the trigger never fired: the move ran on through the part
    motion.missed_touch = true;
    motion.contact_position = contact->centre;
  } else if (contact) {
    trigger_centre = contact->centre;
    motion = m.plan(target, speed, trigger_centre);
    motion.contact_position = contact->centre;
    touched = true;
  } else {
    motion = m.plan(target, speed, target);
  }
  motion.touched = touched;
  if (touched) {
    Vec3 reported = add(trigger_centre, mul(m.options.pre_travel_mm, direction));
    if (m.options.noise_sigma_mm > 0)
      reported = add(reported, mul(m.options.noise_sigma_mm, Vec3{n1, n2, n3}));
    motion.touch_position = reported;
  }
  m.commit(motion);
  if (motion.missed_touch) m.known_free = false;
  else if (!motion.false_touch) m.free_path = std::make_pair(motion.start, motion.end);
  return motion;
}

void Machine::interrupt(const Motion& motion, double t_s) {
  impl_->free_path.reset();
  const double t = std::clamp(t_s, 0.0, motion.duration_s);
  impl_->position = motion.at(t);
  impl_->time_s -= motion.duration_s - t;
  impl_->known_free = false;
}

void Machine::set_position(Vec3 p) noexcept {
  impl_->free_path.reset();
  impl_->position = p;
  impl_->known_free = false;
}

}  // namespace lamina::sim
