#include "sim/arm_emulator.hpp"

#include <boost/asio.hpp>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <map>
#include <unordered_map>
#include <unordered_set>
#include <random>
#include <spdlog/spdlog.h>

#include "drivers/errors.hpp"
#include "sim/part.hpp"

namespace lamina::sim {

namespace asio = boost::asio;
using Clock = std::chrono::steady_clock;

namespace {

Vec3 lerp(const Vec3& a, const Vec3& b, double t) { return {a.x + (b.x - a.x) * t, a.y + (b.y - a.y) * t, a.z + (b.z - a.z) * t}; }
double length(const Vec3& a, const Vec3& b) { return std::hypot(a.x - b.x, a.y - b.y, a.z - b.z); }

/// A loop of stylus-ball centres the operator follows, with its arc length.
struct Path {
  std::vector<Vec3> points;     ///< closed: last == first
  std::vector<double> arc;      ///< cumulative length at each point
  double total() const { return arc.empty() ? 0 : arc.back(); }
  Vec3 at(double s) const {
    if (points.size() == 1) return points[0];
    const auto it = std::upper_bound(arc.begin(), arc.end(), s);
    if (it == arc.end()) return points.back();
    const auto i = static_cast<std::size_t>(it - arc.begin());
    if (i == 0) return points[0];
    const double span = arc[i] - arc[i - 1];
    return lerp(points[i - 1], points[i], span > 0 ? (s - arc[i - 1]) / span : 0);
  }
};

struct Level {
  double z = 0;
  std::vector<Path> paths;
};

/// Chains the mesh's section by z into loops; also yields each point's
/// in-plane outward normal (from the triangles' orientation).
std::vector<std::vector<std::pair<Vec3, Vec3>>> slice(const TriangleMesh& mesh, double z) {
  // Nudge a plane through a vertex so every crossing is proper.
  for (int attempt = 0; attempt < 8; ++attempt) {
    bool on_vertex = false;
    for (const auto& v : mesh.vertices)
      if (std::abs(v.z - z) < 1e-9) {
        on_vertex = true;
        break;
      }
    if (!on_vertex) break;
    z += 1e-7;
  }
  using Key = std::pair<std::uint32_t, std::uint32_t>;
  struct Node {
    Vec3 point;
    Vec3 normal;
    std::vector<Key> next;
  };
  std::map<Key, Node> nodes;
  auto key = [](std::uint32_t a, std::uint32_t b) { return a < b ? Key{a, b} : Key{b, a}; };
  for (const auto& t : mesh.triangles) {
    const Vec3& a = mesh.vertices[t[0]];
    const Vec3& b = mesh.vertices[t[1]];
    const Vec3& c = mesh.vertices[t[2]];
    Key crossing[2];
    int found = 0;
    for (int e = 0; e < 3 && found < 2; ++e) {
      const auto i = t[static_cast<std::size_t>(e)], j = t[static_cast<std::size_t>((e + 1) % 3)];
      const Vec3& p = mesh.vertices[i];
      const Vec3& q = mesh.vertices[j];
      if ((p.z < z) == (q.z < z)) continue;
      const Key k = key(i, j);
      auto& node = nodes[k];
      node.point = lerp(p, q, (z - p.z) / (q.z - p.z));
      crossing[found++] = k;
    }
    if (found != 2) continue;
    const Vec3 u{b.x - a.x, b.y - a.y, b.z - a.z}, v{c.x - a.x, c.y - a.y, c.z - a.z};
    Vec3 n{u.y * v.z - u.z * v.y, u.z * v.x - u.x * v.z, 0};
    const double l = std::hypot(n.x, n.y);
    if (l > 0) n = {n.x / l, n.y / l, 0};
    for (const Key& k : crossing) {
      auto& node = nodes[k];
      node.normal = {node.normal.x + n.x, node.normal.y + n.y, 0};
    }
    nodes[crossing[0]].next.push_back(crossing[1]);
    nodes[crossing[1]].next.push_back(crossing[0]);
  }
  std::vector<std::vector<std::pair<Vec3, Vec3>>> loops;
  std::map<Key, bool> visited;
  for (const auto& [start, unused] : nodes) {
    if (visited[start]) continue;
    std::vector<std::pair<Vec3, Vec3>> loop;
    Key previous = start, current = start;
    for (;;) {
      visited[current] = true;
      const auto& node = nodes[current];
      const double l = std::hypot(node.normal.x, node.normal.y);
      loop.emplace_back(node.point, l > 0 ? Vec3{node.normal.x / l, node.normal.y / l, 0} : Vec3{});
      std::optional<Key> step;
      for (const Key& k : node.next)
        if (k != previous && !visited[k]) {
          step = k;
          break;
        }
      if (!step) break;
      previous = current;
      current = *step;
    }
    if (loop.size() >= 3) loops.push_back(std::move(loop));
  }
  return loops;
}

}  // namespace

std::vector<std::vector<Vec3>> section_contours(const Machine& machine, double z_mm) {
  std::vector<std::vector<Vec3>> out;
  if (!machine.part()) return out;
  for (auto& loop : slice(machine.part()->mesh(), z_mm)) {
    std::vector<Vec3> points;
    for (auto& [p, n] : loop) points.push_back({p.x, p.y, z_mm});
    out.push_back(std::move(points));
  }
  return out;
}

namespace {

/// The ball centre the operator holds against the surface near section point
/// p: c = p + outward * d with the part's distance at c equal to `radius`
/// (to 1e-7 mm), found by secant steps on d from `guess` (the previous
/// point's d: neighbours differ little). The distance is the probe tree's
/// (plain code, no CGAL): this runs for every point of every level.
/// Yields c and its d.
std::pair<Vec3, double> ball_centre(const Part& part, const Vec3& p, const Vec3& outward, double radius, double guess) {
  const ProbeTree& tree = part.probe_tree();
  auto at = [&](double d) { return Vec3{p.x + outward.x * d, p.y + outward.y * d, p.z}; };
  auto gap = [&](double d) { return tree.distance(at(d)) - radius; };
  double d0 = guess > 0 ? guess : radius;
  double g0 = gap(d0);
  if (std::abs(g0) < 1e-7) return {at(d0), d0};
  double d1 = d0 - g0;  // a first step as if the surface normal lay in the plane
  for (int i = 0; i < 30; ++i) {
    const double g1 = gap(d1);
    if (std::abs(g1) < 1e-7) break;
    const double slope = (g1 - g0) / (d1 - d0);
    const double next = slope > 1e-3 ? d1 - g1 / slope : d1 - g1;  // flat or wrong-way slope: plain step
    d0 = d1;
    g0 = g1;
    d1 = next > 0 ? next : d1 / 2;  // never behind the section point
  }
  return {at(d1), d1};
}

/// Whether the ball can be held at `centre` against section point `on`: the
/// way out from `on` to `centre` runs through air. The distance is unsigned,
/// so in a crack or slit narrower than the ball the search above lands behind
/// the opposite wall, inside the material, still at the radius from the
/// surface; a hand cannot put the ball there, and the operator slides over
/// the crack's mouth instead.
bool reachable(const Part& part, const Vec3& on, const Vec3& centre, double radius) {
  const Vec3 out{centre.x - on.x, centre.y - on.y, centre.z - on.z};
  const double len = std::sqrt(out.x * out.x + out.y * out.y + out.z * out.z);
  if (len < 1e-9) return false;
  // A thin needle from just off the surface: it leaves the section point's
  // own face at once and touches any other wall on the way.
  const double start = 0.01 * radius, needle = 0.001 * radius;
  if (len <= start) return true;
  const Vec3 from{on.x + out.x / len * start, on.y + out.y / len * start, on.z + out.z / len * start};
  return !part.probe_tree().first_contact(from, centre, needle).has_value();
}

/// The curve the ball centre follows on a level: the points of the plane at
/// the stylus radius from the part. The operator's hand slides the ball
/// along it, never through the part: where the section has a crack, a slit
/// or a notch under an overhang the ball cannot enter, the curve passes over
/// the mouth, and it never doubles back (a path made of one ball centre per
/// section point, in section order, did: its passes crossed). Found by
/// marching squares on a grid of `step`, tracked cell by cell from a seed
/// centre, so only the cells along the curve are evaluated; each grid-edge
/// crossing is interpolated linearly (the distance is smooth there: about
/// 0.3 um off for a 0.25 mm step on a 26 mm sphere).
class BallCurveTracker {
public:
  BallCurveTracker(const ProbeTree& tree, double z, double radius, double step)
      : tree_(tree), z_(z), radius_(radius), step_(step) {}

  /// The closed curve through the crossed cell nearest `seed`, in order with
  /// the part on its left, first point repeated last; empty when that curve
  /// was tracked already or does not close within `max_cells`.
  std::vector<Vec3> track(const Vec3& seed, std::size_t max_cells) {
    const long i0 = static_cast<long>(std::floor(seed.x / step_));
    const long j0 = static_cast<long>(std::floor(seed.y / step_));
    for (long r = 0; r <= 1; ++r)
      for (long di = -r; di <= r; ++di)
        for (long dj = -r; dj <= r; ++dj) {
          if (std::max(std::labs(di), std::labs(dj)) != r) continue;
          const long i = i0 + di, j = j0 + dj;
          for (int e = 0; e < 4; ++e)
            if (entry(i, j, e)) return follow(i, j, e, max_cells);
        }
    return {};
  }

private:
  static std::uint64_t key(long i, long j) {
    return (static_cast<std::uint64_t>(static_cast<std::uint32_t>(i)) << 32) | static_cast<std::uint32_t>(j);
  }
  /// Distance minus radius at grid corner (i, j).
  double value(long i, long j) {
    const auto [it, added] = corners_.try_emplace(key(i, j), 0.0);
    if (added) it->second = tree_.distance({static_cast<double>(i) * step_, static_cast<double>(j) * step_, z_}) - radius_;
    return it->second;
  }
  /// Corner k of cell (i, j), counter-clockwise from the lower left; edge k
  /// runs from corner k to corner k + 1.
  static void corner(long i, long j, int k, long& ci, long& cj) {
    ci = i + (k == 1 || k == 2);
    cj = j + (k >= 2);
  }
  bool negative(long i, long j, int k) {
    long ci, cj;
    corner(i, j, k, ci, cj);
    return value(ci, cj) < 0;
  }
  /// The curve enters cell (i, j) through edge e (with the near side, below
  /// the radius, on its left) and that crossing is not on a tracked curve.
  bool entry(long i, long j, int e) {
    return negative(i, j, e) && !negative(i, j, (e + 1) % 4) && !used_.count(edge_key(i, j, e));
  }
  /// A grid edge's own key, the same from both cells that share it.
  static std::uint64_t edge_key(long i, long j, int e) {
    switch (e) {
      case 0: return key(i, j) * 2;
      case 1: return key(i + 1, j) * 2 + 1;
      case 2: return key(i, j + 1) * 2;
      default: return key(i, j) * 2 + 1;
    }
  }
  Vec3 crossing(long i, long j, int e) {
    long ai, aj, bi, bj;
    corner(i, j, e, ai, aj);
    corner(i, j, (e + 1) % 4, bi, bj);
    const double fa = value(ai, aj), fb = value(bi, bj);
    const double t = fa / (fa - fb);
    return {(static_cast<double>(ai) + t * static_cast<double>(bi - ai)) * step_,
            (static_cast<double>(aj) + t * static_cast<double>(bj - aj)) * step_, z_};
  }
  /// The edge the curve leaves cell (i, j) by, having entered through e.
  int exit_of(long i, long j, int e) {
    bool neg[4];
    for (int k = 0; k < 4; ++k) neg[k] = negative(i, j, k);
    int exits = 0, exit = -1;
    for (int k = 0; k < 4; ++k)
      if (!neg[k] && neg[(k + 1) % 4]) ++exits, exit = k;
    if (exits == 1) return exit;
    // A saddle: the mean of the corners says whether the near corners join.
    double mean = 0;
    for (int k = 0; k < 4; ++k) {
      long ci, cj;
      corner(i, j, k, ci, cj);
      mean += value(ci, cj) / 4;
    }
    return mean < 0 ? (e + 1) % 4 : (e + 3) % 4;
  }
  std::vector<Vec3> follow(long i, long j, int e, std::size_t max_cells) {
    const long si = i, sj = j;
    const int se = e;
    std::vector<Vec3> curve{crossing(i, j, e)};
    std::vector<std::uint64_t> edges{edge_key(i, j, e)};
    for (std::size_t n = 0; n < max_cells; ++n) {
      const int out = exit_of(i, j, e);
      // Into the neighbour across `out`, entering by its opposite edge.
      static constexpr long di[4] = {0, 1, 0, -1}, dj[4] = {-1, 0, 1, 0};
      i += di[out], j += dj[out];
      e = (out + 2) % 4;
      if (i == si && j == sj && e == se) {
        for (auto k : edges) used_.insert(k);
        curve.push_back(curve.front());
        return curve;
      }
      curve.push_back(crossing(i, j, e));
      edges.push_back(edge_key(i, j, e));
    }
    return {};
  }

  const ProbeTree& tree_;
  double z_, radius_, step_;
  std::unordered_map<std::uint64_t, double> corners_;
  std::unordered_set<std::uint64_t> used_;
};

class Operator {
public:
  Operator(asio::io_context& io, Machine& machine, const ArmEmulatorOptions& options,
           std::shared_ptr<spdlog::logger> log, std::shared_ptr<EmulatorControl> control)
      : io_(io),
        machine_(machine),
        options_(options),
        log_(std::move(log)),
        control_(std::move(control)),
        link_(io, log_, EmulatorLink::Events{[this] { connected(); }, [this](const char*, std::size_t) { started_ = true; }}),
        timer_(io),
        rng_(options.seed),
        byte_faults_(options.faults, options.seed ^ 0xa5a5a5a5ull),
        link_faults_(options.faults, options.time_scale) {
    plan();
  }

  drivers::Result<std::string> start() {
    auto endpoint = open_link(link_, *control_, options_.pty_link, options_.host, options_.port);
    if (!endpoint) return endpoint;
    next_tick_ = Clock::now();
    tick();
    return endpoint;
  }

  void shutdown() {
    timer_.cancel();
    link_.take_down();
    control_->listening = false;
  }

  void link_faults() { apply_link_faults(link_, link_faults_, *control_, *log_, "arm emulator"); }

private:
  /// Every level is cut and its ball path found before the link comes up:
  /// done while streaming, a level's planning would stall the 100 Hz stream
  /// (a reader takes a 200 ms gap for a dropout).
  void plan() {
    for (double z = options_.from_z_mm; z <= options_.to_z_mm + 1e-9; z += options_.step_z_mm) {
      Level level;
      level.z = z;
      plan_level(level);
      levels_.push_back(std::move(level));
    }
    const auto& env = machine_.options().envelope;
    rest_ = {(env.min.x + env.max.x) / 2, (env.min.y + env.max.y) / 2, env.max.z};
    log_->info("arm emulator: {} level(s) planned", levels_.size());
  }

  void plan_level(Level& level) const {
    const auto& part = machine_.part();
    if (!part) return;
    const double radius = machine_.options().stylus_radius_mm;
    const double step = std::min(0.25, radius / 4);
    BallCurveTracker tracker(part->probe_tree(), level.z, radius, step);
    const auto loops = slice(part->mesh(), level.z);
    double section_length = 0;
    for (const auto& loop : loops)
      for (std::size_t k = 0; k < loop.size(); ++k) section_length += length(loop[k].first, loop[(k + 1) % loop.size()].first);
    // A curve is at most a few times longer than the section it goes round.
    const auto max_cells = static_cast<std::size_t>(8 * section_length / step) + 1000;
    for (const auto& loop : loops) {
      // Seeds: the ball against each section point; each curve is tracked
      // once, from the first seed on it.
      double d = 0;
      for (const auto& [p, n] : loop) {
        const Vec3 on{p.x, p.y, level.z};
        auto [centre, offset] = ball_centre(*part, on, n, radius, d);
        d = offset;
        if (!reachable(*part, on, centre, radius)) continue;  // a crack or slit narrower than the ball
        Path path;
        path.points = tracker.track(centre, max_cells);
        if (path.points.size() < 4) continue;
        double s = 0;
        for (std::size_t i = 0; i < path.points.size(); ++i) {
          if (i) s += length(path.points[i - 1], path.points[i]);
          path.arc.push_back(s);
        }
        // A pocket the ball fits into but that no contour runs round is no
        // contour the operator traces.
        if (path.total() < 3 * options_.point_spacing_mm) continue;
        level.paths.push_back(std::move(path));
      }
    }
  }

  void connected() {
    send("# lamina-sim arm ready: send any byte to start the trace");
  }

  void send(std::string text) {
    text += "\r\n";
    const bool on = control_->faults_enabled.load();
    const auto& f = options_.faults;
    if (on && f.silence_after_requests && control_->commands.load() >= *f.silence_after_requests) return;
    ++control_->commands;
    if (link_.queued() > 64) return;  // nobody reads: a serial arm cannot buffer either
    if (on) {
      byte_faults_.apply(text);
      if (f.delay_ms > 0) {
        link_.send_after(std::move(text), f.delay_ms);
        return;
      }
    }
    link_.send(std::move(text));
  }

  void sample(const Vec3& p, unsigned buttons) {
    std::normal_distribution<double> jitter(0, options_.jitter_mm);
    const Vec3 hand{p.x + jitter(rng_), p.y + jitter(rng_), p.z + jitter(rng_)};
    machine_.set_position(hand);
    char b[160];
    std::snprintf(b, sizeof b, "P %.0f %.4f %.4f %.4f %u", t_ms_, hand.x, hand.y, hand.z, buttons);
    send(b);
  }

  /// One sample period of the operator's work.
  void step() {
    const double dt_s = 1.0 / options_.rate_hz;
    if (!started_ || level_ >= levels_.size()) {
      if (started_ && !announced_done_) {
        announced_done_ = true;
        send("# trace done");
      }
      sample(rest_, 0);
      return;
    }
    machine_.spend_time(dt_s);  // the operator's time, from the first level to the last
    Level& level = levels_[level_];
    if (path_ == 0 && s_ == 0 && !level_announced_) {
      level_announced_ = true;
      char b[96];
      std::snprintf(b, sizeof b, "# level %zu z=%.3f contours=%zu", level_ + 1, level.z, level.paths.size());
      send(b);
    }
    if (level.paths.empty()) {
      sample({rest_.x, rest_.y, level.z}, drivers_end_of_level);
      next_level();
      return;
    }
    const Path& path = level.paths[path_];
    const double s = s_;
    unsigned buttons = 0;
    if (s >= next_take_ && !pressed_last_) {  // a press is one sample; the button is released between presses
      buttons |= drivers_take_point;
      next_take_ += options_.point_spacing_mm;
    }
    const bool last_of_path = s >= path.total();
    const bool last_of_level = last_of_path && path_ + 1 == level.paths.size();
    if (last_of_level) buttons |= drivers_end_of_level;
    pressed_last_ = (buttons & drivers_take_point) != 0;
    sample(path.at(std::min(s, path.total())), buttons);
    if (last_of_path) {
      ++path_;
      s_ = 0;
      next_take_ = 0;
      if (last_of_level) next_level();
      return;
    }
    s_ += options_.hand_speed_mm_per_s * dt_s;
  }

  void next_level() {
    ++level_;
    path_ = 0;
    s_ = 0;
    next_take_ = 0;
    level_announced_ = false;
  }

  void tick() {
    if (link_.up()) step();
    t_ms_ += 1000.0 / options_.rate_hz;
    next_tick_ += std::chrono::microseconds(static_cast<long long>(1e6 / options_.rate_hz / options_.time_scale));
    timer_.expires_at(next_tick_);
    timer_.async_wait([this](const boost::system::error_code& ec) {
      if (!ec) tick();
    });
  }

  static constexpr unsigned drivers_take_point = 1u, drivers_end_of_level = 2u;

  asio::io_context& io_;
  Machine& machine_;
  const ArmEmulatorOptions& options_;
  std::shared_ptr<spdlog::logger> log_;
  std::shared_ptr<EmulatorControl> control_;
  EmulatorLink link_;
  asio::steady_timer timer_;
  std::mt19937_64 rng_;
  ByteFaults byte_faults_;
  LinkFaultSchedule link_faults_;
  Clock::time_point next_tick_;
  std::vector<Level> levels_;
  Vec3 rest_;
  bool started_ = false, pressed_last_ = false, announced_done_ = false, level_announced_ = false;
  std::size_t level_ = 0, path_ = 0;
  double s_ = 0, next_take_ = 0, t_ms_ = 0;
};

}  // namespace

drivers::Result<void> run_arm_emulator(Machine& machine, const ArmEmulatorOptions& options,
                                       std::shared_ptr<spdlog::logger> log, const std::atomic<bool>& stop) {
  if (!(options.time_scale > 0) || !(options.rate_hz > 0) || !(options.step_z_mm > 0))
    return drivers::make_error(drivers::DeviceError::rejected, "time scale, rate and level step must be positive");
  if (!log) log = spdlog::default_logger();
  auto control = options.control ? options.control : std::make_shared<EmulatorControl>();
  asio::io_context io;
  Operator op(io, machine, options, log, control);
  auto endpoint = op.start();
  if (!endpoint) return endpoint.error();
  log->info("arm emulator: serving on {}", *endpoint);
  if (options.on_ready) options.on_ready(*endpoint);
  run_until_stopped(io, stop, [&] { op.link_faults(); }, [&] { op.shutdown(); });
  return {};
}

}  // namespace lamina::sim
