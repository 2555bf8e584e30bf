#include "sim/grbl_emulator.hpp"

#include <boost/asio.hpp>
#include <charconv>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <deque>
#include <map>
#include <optional>
#include <spdlog/spdlog.h>

#include "drivers/errors.hpp"
#include "drivers/grbl_parser.hpp"

namespace lamina::sim {

namespace asio = boost::asio;
using drivers::DeviceError;
using Clock = std::chrono::steady_clock;

// ---------------------------------------------------------------------------
// The firmware

namespace {

constexpr const char* k_banner = "Grbl 1.1h ['$' for help]";
constexpr std::size_t k_planner_blocks = 15;  // BLOCK_BUFFER_SIZE - 1

std::string format3(double v) {
  char b[48];
  std::snprintf(b, sizeof b, "%.3f", std::abs(v) < 5e-4 ? 0.0 : v);
  return b;
}

std::string format_position(const Vec3& p) { return format3(p.x) + "," + format3(p.y) + "," + format3(p.z); }

/// One planner block (or a synchronous cycle) as GRBL executes it.
struct Block {
  enum class Kind { move, probe, home, dwell } kind = Kind::move;
  Vec3 target;
  double feed_mm_per_min = 0;
  bool rapid = false;
  int probe_mode = 3;        ///< G38.2 .. G38.5
  double dwell_s = 0;
  bool reply_when_done = false;  ///< the line's "ok" waits for this block (G38, G4, $H)
};

/// The words of one G-code line.
struct Words {
  std::vector<int> g10;  ///< G numbers times ten (38.2 -> 382)
  std::vector<int> m;
  std::optional<double> x, y, z, f, p, s, t, n;
};

int parse_words(std::string_view line, Words& w) {
  std::size_t i = 0;
  while (i < line.size()) {
    const char letter = line[i++];
    if (letter < 'A' || letter > 'Z') return 1;  // expected a command letter
    std::size_t j = i;
    while (j < line.size() && ((line[j] >= '0' && line[j] <= '9') || line[j] == '.' || line[j] == '-' || line[j] == '+'))
      ++j;
    std::string_view number = line.substr(i, j - i);
    i = j;
    if (!number.empty() && number.front() == '+') number.remove_prefix(1);
    double value = 0;
    const auto [ptr, ec] = std::from_chars(number.data(), number.data() + number.size(), value);
    if (number.empty() || ec != std::errc() || ptr != number.data() + number.size() || !std::isfinite(value))
      return 2;  // bad number format
    auto set = [&](std::optional<double>& slot) {
      if (slot) return 25;  // word repeated
      slot = value;
      return 0;
    };
    int status = 0;
    switch (letter) {
      case 'G': w.g10.push_back(static_cast<int>(std::lround(value * 10))); break;
      case 'M': w.m.push_back(static_cast<int>(std::lround(value))); break;
      case 'X': status = set(w.x); break;
      case 'Y': status = set(w.y); break;
      case 'Z': status = set(w.z); break;
      case 'F': status = set(w.f); break;
      case 'P': status = set(w.p); break;
      case 'S': status = set(w.s); break;
      case 'T': status = set(w.t); break;
      case 'N': status = set(w.n); break;
      default: status = 20;  // I, J, K, R, L, A..: not in this machine's dialect
    }
    if (status) return status;
  }
  return 0;
}

class Firmware {
public:
  Firmware(asio::io_context& io, Machine& machine, const GrblEmulatorOptions& options,
           std::shared_ptr<spdlog::logger> log, std::shared_ptr<EmulatorControl> control)
      : io_(io),
        machine_(machine),
        options_(options),
        log_(std::move(log)),
        control_(std::move(control)),
        link_(io, log_, EmulatorLink::Events{[this] { power_on(); }, [this](const char* d, std::size_t n) { receive(d, n); }}),
        motion_timer_(io),
        byte_faults_(options.faults, options.seed ^ 0x9e3779b97f4a7c15ull),
        link_faults_(options.faults, options.time_scale) {
    const auto& env = machine_.options().envelope;
    const double max_feed = machine_.options().max_feed_mm_per_min;
    const double accel_mm_per_s2 = machine_.options().acceleration_mm_per_s2;
    settings_ = {{0, 10},  {1, 25},   {2, 0},    {3, 0},    {4, 0},    {5, 0},     {6, 0},     {10, 1},
                 {11, 0.010}, {12, 0.002}, {13, 0}, {20, options.soft_limits ? 1.0 : 0.0}, {21, 1},
                 {22, options.homing_enabled ? 1.0 : 0.0}, {23, 0}, {24, 25}, {25, 500}, {26, 250}, {27, 1},
                 {30, 1000}, {31, 0}, {32, 0}, {100, 250}, {101, 250}, {102, 250}, {110, max_feed},
                 {111, max_feed}, {112, max_feed}, {120, accel_mm_per_s2},
                 {121, accel_mm_per_s2}, {122, accel_mm_per_s2}, {130, env.max.x - env.min.x},
                 {131, env.max.y - env.min.y}, {132, env.max.z - env.min.z}};
  }

  drivers::Result<std::string> start() {
    return open_link(link_, *control_, options_.pty_link, options_.host, options_.port);
  }

  /// Called every few ms: link faults.
  void tick() {
    apply_link_faults(link_, link_faults_, *control_, *log_, "grbl emulator", [this] { abort_all(); });
  }

  void shutdown() {
    motion_timer_.cancel();
    link_.take_down();
    control_->listening = false;
  }

private:
  struct Active {
    Block block;
    Motion motion;
    Clock::time_point started;
  };

  bool faults_on() const { return control_->faults_enabled.load(); }

  double elapsed_machine_s() const {
    if (!active_) return 0;
    const double t = std::chrono::duration<double>(Clock::now() - active_->started).count() * options_.time_scale;
    return std::min(t, active_->motion.duration_s);
  }

  Vec3 current_position() const { return active_ ? active_->motion.at(elapsed_machine_s()) : machine_.position(); }

  double setting(int id) const {
    const auto it = settings_.find(id);
    return it == settings_.end() ? 0.0 : it->second;
  }

  // --- output -------------------------------------------------------------

  void send_line(const std::string& text) {
    std::string bytes = text + "\r\n";
    if (faults_on()) {
      byte_faults_.apply(bytes);
      if (options_.faults.delay_ms > 0) {
        link_.send_after(std::move(bytes), options_.faults.delay_ms);
        return;
      }
    }
    link_.send(std::move(bytes));
  }

  void banner() {
    send_line("");
    send_line(k_banner);
    if (alarm_) send_line("[MSG:'$H'|'$X' to unlock]");
  }

  // --- resets -------------------------------------------------------------

  /// Stop everything, as GRBL's mc_reset + re-initialisation; yields the
  /// alarm a reset in motion raises (0 when none).
  int abort_all() {
    int alarm = 0;
    if (active_) {
      if (active_->block.kind != Block::Kind::dwell) {
        machine_.interrupt(active_->motion, elapsed_machine_s());
        alarm = active_->block.kind == Block::Kind::home ? 6 : 3;
      }
      active_.reset();
    }
    motion_timer_.cancel();
    planner_.clear();
    rx_.clear();
    line_.clear();
    line_overflow_ = false;
    held_ = false;
    sync_wait_ = false;
    critical_ = false;
    absolute_ = true;
    inches_ = false;
    motion_mode_ = 0;
    feed_ = 0;
    planned_ = machine_.position();
    return alarm;
  }

  void soft_reset() {
    ++control_->resets;
    const int alarm = abort_all();
    if (alarm) {
      alarm_ = true;
      in_contact_ = false;
      send_line("ALARM:" + std::to_string(alarm));
    }
    banner();
  }

  void power_on() {
    ++control_->resets;
    abort_all();
    in_contact_ = false;
    alarm_ = setting(22) != 0;
    banner();
  }

  /// A critical alarm (hard or soft limit): motion stops dead, nothing but
  /// '?' and ^X until a reset.
  void critical_alarm(int code) {
    if (active_ && active_->block.kind != Block::Kind::dwell) machine_.interrupt(active_->motion, elapsed_machine_s());
    active_.reset();
    motion_timer_.cancel();
    planner_.clear();
    held_ = false;
    sync_wait_ = false;
    alarm_ = true;
    critical_ = true;
    in_contact_ = false;
    planned_ = machine_.position();
    send_line("ALARM:" + std::to_string(code));
    send_line("[MSG:Reset to continue]");
  }

  // --- input --------------------------------------------------------------

  void receive(const char* data, std::size_t n) {
    for (std::size_t i = 0; i < n; ++i) {
      const auto c = static_cast<unsigned char>(data[i]);
      switch (c) {
        case '?': send_line(status_report()); continue;
        case '!': feed_hold(); continue;
        case '~': cycle_start(); continue;
        case 0x18: soft_reset(); continue;
        default: break;
      }
      if (c >= 0x80) continue;  // extended real-time commands (overrides): not emulated, never buffered
      if (rx_.size() >= drivers::grbl::k_rx_buffer_size) {
        ++control_->rx_overflow_bytes;  // the serial ISR drops bytes when the ring is full
        continue;
      }
      rx_.push_back(static_cast<char>(c));
    }
    process();
  }

  void process() {
    std::size_t used = 0;
    while (used < rx_.size() && !sync_wait_ && !critical_ && planner_.size() < k_planner_blocks && link_.up()) {
      const char c = rx_[used++];
      if (c == '\n' || c == '\r') {
        std::string line = std::move(line_);
        const bool overflow = line_overflow_;
        line_.clear();
        line_overflow_ = false;
        handle_line(line, overflow);
      } else if (line_.size() >= drivers::grbl::k_max_command_length - 1) {
        line_overflow_ = true;
      } else {
        line_.push_back(c);
      }
    }
    rx_.erase(0, std::min(used, rx_.size()));
  }

  void handle_line(const std::string& raw, bool overflow) {
    // GRBL's pre-processing: no spaces or control characters, comments out, upper case.
    std::string line;
    int paren = 0;
    bool semicolon = false;
    for (char c : raw) {
      if (semicolon) break;
      if (paren) {
        if (c == ')') paren = 0;
        continue;
      }
      if (c == '(') paren = 1;
      else if (c == ';') semicolon = true;
      else if (c > ' ' && c < 0x7f) line.push_back(static_cast<char>(c >= 'a' && c <= 'z' ? c - 32 : c));
    }
    if (overflow) {
      send_line("error:11");
      return;
    }
    if (line.empty()) {
      send_line("ok");
      return;
    }
    const auto n = ++control_->commands;
    tick();  // disconnect-commands: the link goes down as command N arrives, unanswered
    if (!link_.up()) return;
    if (faults_on()) {
      const auto& f = options_.faults;
      if (f.alarm_at_command && !alarm_fired_ && n >= *f.alarm_at_command) {
        alarm_fired_ = true;
        log_->info("grbl emulator: fault: hard limit alarm at command {}", n);
        critical_alarm(1);
        return;
      }
    }
    const int status = line.front() == '$' ? system_command(line) : gcode(line);
    if (status < 0) return;  // the reply comes later (a cycle) or never (a critical alarm)
    send_line(status == 0 ? std::string("ok") : "error:" + std::to_string(status));
  }

  bool idle_or_alarm() const { return !active_ && planner_.empty() && !held_; }

  int system_command(const std::string& line) {
    const std::string_view cmd = std::string_view(line).substr(1);
    if (cmd.empty()) {
      send_line("[HLP:$$ $# $G $I $N $x=val $Nx=line $J=line $SLP $C $X $H ~ ! ? ctrl-x]");
      return 0;
    }
    if (cmd == "G") {
      send_line(parser_state());
      return 0;
    }
    if (!idle_or_alarm()) return 8;
    if (cmd == "$") {
      for (const auto& [id, value] : settings_) {
        const bool integer = !(id == 11 || id == 12 || id == 24 || id == 25 || id == 27 || id >= 100);
        char b[64];
        if (integer) std::snprintf(b, sizeof b, "$%d=%d", id, static_cast<int>(std::lround(value)));
        else std::snprintf(b, sizeof b, "$%d=%.3f", id, value);
        send_line(b);
      }
      return 0;
    }
    if (cmd == "#") {
      for (const char* wcs : {"G54", "G55", "G56", "G57", "G58", "G59", "G28", "G30", "G92"})
        send_line(std::string("[") + wcs + ":0.000,0.000,0.000]");
      send_line("[TLO:0.000]");
      send_line("[PRB:" + format_position(last_probe_) + ":" + (last_probe_success_ ? "1" : "0") + "]");
      return 0;
    }
    if (cmd == "I") {
      send_line("[VER:1.1h.20190830:]");
      send_line("[OPT:V,15,128]");
      return 0;
    }
    if (cmd == "N") {
      send_line("$N0=");
      send_line("$N1=");
      return 0;
    }
    if (cmd == "X") {
      if (alarm_) send_line("[MSG:Caution: Unlocked]");
      alarm_ = false;
      return 0;
    }
    if (cmd == "H") {
      if (setting(22) == 0) return 5;
      Block b;
      b.kind = Block::Kind::home;
      b.reply_when_done = true;
      planner_.push_back(b);
      sync_wait_ = true;
      start_next();
      return -1;
    }
    // $N=V
    const auto eq = cmd.find('=');
    int id = -1;
    if (eq == std::string_view::npos) return 3;
    const auto [p1, e1] = std::from_chars(cmd.data(), cmd.data() + eq, id);
    if (e1 != std::errc() || p1 != cmd.data() + eq) return 3;
    double value = 0;
    const auto v = cmd.substr(eq + 1);
    const auto [p2, e2] = std::from_chars(v.data(), v.data() + v.size(), value);
    if (v.empty() || e2 != std::errc() || p2 != v.data() + v.size()) return 2;
    if (value < 0) return 4;
    if (!settings_.count(id)) return 3;
    if (id == 20 && value != 0 && setting(22) == 0) return 10;
    settings_[id] = value;
    return 0;
  }

  std::string parser_state() const {
    const char* motion = motion_mode_ == 0 ? "G0" : motion_mode_ == 10 ? "G1" : motion_mode_ == 800 ? "G80" : nullptr;
    std::string m = motion ? motion : "G38." + std::to_string(motion_mode_ % 10);
    char feed[32];
    std::snprintf(feed, sizeof feed, "%.0f", feed_);
    return "[GC:" + m + " G54 G17 " + (inches_ ? "G20" : "G21") + " " + (absolute_ ? "G90" : "G91") +
           " G94 M5 M9 T0 F" + feed + " S0]";
  }

  /// Execute a G-code line: 0 ok, >0 error:N, -1 the reply comes later.
  int gcode(const std::string& line) {
    Words w;
    if (const int status = parse_words(line, w)) return status;
    if (alarm_) return 9;
    int motion = -1, units = -1, distance = -1;
    bool dwell = false;
    for (int g : w.g10) {
      switch (g) {
        case 0: case 10: case 382: case 383: case 384: case 385: case 800:
          if (motion >= 0) return 21;
          motion = g;
          break;
        case 200: case 210:
          if (units >= 0) return 21;
          units = g;
          break;
        case 900: case 910:
          if (distance >= 0) return 21;
          distance = g;
          break;
        case 40: dwell = true; break;
        case 170: case 400: case 490: case 530: case 540: case 550: case 560: case 570: case 580: case 590:
        case 610: case 940:
          break;  // accepted: single plane, no compensation, no offsets, units per minute
        default: return 20;
      }
    }
    for (int m : w.m) {
      switch (m) {
        case 0: case 1: case 2: case 30: case 3: case 4: case 5: case 7: case 8: case 9: break;
        default: return 20;
      }
    }
    if (w.f && *w.f < 0) return 4;
    if (w.p && *w.p < 0) return 4;
    if (dwell && !w.p) return 28;
    const bool axes = w.x || w.y || w.z;
    const int mode = motion >= 0 ? motion : motion_mode_;
    if (axes && mode == 800) return 31;
    if ((mode == 382 || mode == 383 || mode == 384 || mode == 385) && motion >= 0 && !axes) return 26;
    const bool new_inches = units >= 0 ? units == 200 : inches_;
    const bool new_absolute = distance >= 0 ? distance == 900 : absolute_;
    const double scale = new_inches ? 25.4 : 1.0;
    const double new_feed = w.f ? *w.f * scale : feed_;
    Vec3 target = planned_;
    auto axis = [&](const std::optional<double>& word, double& coordinate) {
      if (word) coordinate = new_absolute ? *word * scale : coordinate + *word * scale;
    };
    axis(w.x, target.x);
    axis(w.y, target.y);
    axis(w.z, target.z);
    const bool moves = axes && mode != 800;
    if (moves && mode != 0 && !(new_feed > 0)) return 22;
    const bool probe = mode == 382 || mode == 383 || mode == 384 || mode == 385;
    if (moves && probe && target == planned_) {
      machine_.count_refused();
      return 33;
    }
    // The line is valid: commit the modal state.
    inches_ = new_inches;
    absolute_ = new_absolute;
    feed_ = new_feed;
    if (motion >= 0) motion_mode_ = motion;
    const bool probe_move = moves && probe;
    bool later = false;
    if (dwell) {
      Block b;
      b.kind = Block::Kind::dwell;
      b.dwell_s = *w.p;
      b.reply_when_done = !moves;  // G4 syncs: "ok" once the planner is empty and the dwell is over
      planner_.push_back(b);
      later = true;
    }
    if (moves) {
      if (setting(20) != 0 && !within_travel(target)) {
        critical_alarm(2);
        return -1;
      }
      Block b;
      b.target = target;
      b.feed_mm_per_min = feed_;
      b.rapid = mode == 0;
      if (probe_move) {
        b.kind = Block::Kind::probe;
        b.probe_mode = mode - 380;
      }
      b.reply_when_done = probe_move || dwell;  // G38 is synchronous; plain moves answer when queued
      later = later || b.reply_when_done;
      planned_ = target;  // a probe corrects it to where it really stopped
      planner_.push_back(b);
    }
    if (later) sync_wait_ = true;
    start_next();
    return later ? -1 : 0;
  }

  bool within_travel(const Vec3& p) const {
    const auto& env = machine_.options().envelope;
    const double eps = 1e-9;
    return p.x >= env.min.x - eps && p.y >= env.min.y - eps && p.z >= env.min.z - eps &&
           p.x <= env.min.x + setting(130) + eps && p.y <= env.min.y + setting(131) + eps &&
           p.z <= env.min.z + setting(132) + eps;
  }

  // --- execution ----------------------------------------------------------

  void start_next() {
    while (!active_ && !held_ && !critical_ && !planner_.empty()) {
      Block b = planner_.front();
      planner_.pop_front();
      if (!begin(b)) continue;
    }
  }

  /// Start a block; false when it ended at once (an error was reported).
  bool begin(const Block& b) {
    drivers::Result<Motion> motion = Motion{};
    switch (b.kind) {
      case Block::Kind::move:
        motion = machine_.move(b.target, b.rapid ? machine_.options().rapid_feed_mm_per_min : b.feed_mm_per_min);
        if (!motion) {
          const bool collision = motion.error().code == DeviceError::probe_in_contact;
          log_->info("grbl emulator: move refused by the machine: {}", motion.error().message);
          if (collision) send_line("[MSG:Stylus collision: the move would hit the part]");
          critical_alarm(1);  // a crash or an axis at its limit switch: a hard limit
          return false;
        }
        in_contact_ = false;
        break;
      case Block::Kind::probe:
        if (b.probe_mode >= 4) {  // probe away: must start in contact; contact is lost at once
          if (!in_contact_) return probe_initial_state_failure(b);
          last_probe_ = machine_.position();
          last_probe_success_ = true;
          send_line("[PRB:" + format_position(last_probe_) + ":1]");
          in_contact_ = false;
          finish_reply(b);
          return false;
        }
        motion = machine_.probe(b.target, b.feed_mm_per_min);
        if (!motion) {
          if (motion.error().code == DeviceError::probe_in_contact) return probe_initial_state_failure(b);
          log_->info("grbl emulator: probe refused by the machine: {}", motion.error().message);
          critical_alarm(1);
          return false;
        }
        break;
      case Block::Kind::home: {
        motion = machine_.home();
        if (!motion) {
          send_line("ALARM:9");
          alarm_ = true;
          finish_reply(b);
          return false;
        }
        break;
      }
      case Block::Kind::dwell: {
        Motion still;
        still.start = still.end = machine_.position();
        still.duration_s = b.dwell_s;
        motion = still;
        break;
      }
    }
    active_ = Active{b, motion.value(), Clock::now()};
    const double real_s = active_->motion.duration_s / options_.time_scale;
    motion_timer_.expires_after(std::chrono::microseconds(static_cast<long long>(real_s * 1e6)));
    motion_timer_.async_wait([this](const boost::system::error_code& ec) {
      if (!ec) finish();
    });
    return true;
  }

  bool probe_initial_state_failure(const Block& b) {
    send_line("ALARM:4");
    alarm_ = true;
    planner_.clear();
    planned_ = machine_.position();
    finish_reply(b);
    return false;
  }

  void finish_reply(const Block& b) {
    if (b.reply_when_done) {
      send_line("ok");
      sync_wait_ = false;
      asio::post(io_, [this] { process(); });
    }
  }

  void finish() {
    if (!active_) return;
    const Active done = *active_;
    active_.reset();
    const Block& b = done.block;
    if (b.kind == Block::Kind::probe) {
      planned_ = machine_.position();
      if (done.motion.touched) {
        last_probe_ = done.motion.touch_position;
        last_probe_success_ = true;
        in_contact_ = true;
        send_line("[PRB:" + format_position(last_probe_) + ":1]");
      } else {
        last_probe_ = done.motion.end;
        last_probe_success_ = false;
        if (b.probe_mode == 2 || b.probe_mode == 4) {
          send_line("ALARM:5");
          alarm_ = true;
          planner_.clear();
        }
        send_line("[PRB:" + format_position(last_probe_) + ":0]");
      }
    }
    if (b.kind == Block::Kind::home) {
      alarm_ = false;
      planned_ = machine_.position();
    }
    finish_reply(b);
    start_next();
    process();
  }

  void feed_hold() {
    if (alarm_ || held_) return;
    if (active_) {
      if (active_->block.kind != Block::Kind::move && active_->block.kind != Block::Kind::probe) return;
      machine_.interrupt(active_->motion, elapsed_machine_s());
      motion_timer_.cancel();
      planner_.push_front(active_->block);  // resumed from where it stopped by cycle start
      active_.reset();
    }
    held_ = true;
  }

  void cycle_start() {
    if (!held_) return;
    held_ = false;
    start_next();
    process();
  }

  std::string status_report() const {
    std::string state;
    if (alarm_) state = "Alarm";
    else if (active_ && active_->block.kind == Block::Kind::home) state = "Home";
    else if (held_) state = "Hold:0";
    else if (active_ || !planner_.empty()) state = "Run";
    else state = "Idle";
    char fs[64];
    const double feed = active_ && active_->block.kind != Block::Kind::dwell
                            ? (active_->block.rapid ? machine_.options().rapid_feed_mm_per_min : active_->block.feed_mm_per_min)
                            : 0.0;
    std::snprintf(fs, sizeof fs, "|FS:%.0f,0", feed);
    return "<" + state + "|MPos:" + format_position(current_position()) + fs + ">";
  }

  asio::io_context& io_;
  Machine& machine_;
  const GrblEmulatorOptions& options_;
  std::shared_ptr<spdlog::logger> log_;
  std::shared_ptr<EmulatorControl> control_;
  EmulatorLink link_;
  asio::steady_timer motion_timer_;
  ByteFaults byte_faults_;
  LinkFaultSchedule link_faults_;
  bool alarm_fired_ = false;

  std::map<int, double> settings_;
  std::string rx_;             ///< the 128-byte serial receive buffer
  std::string line_;           ///< the line being assembled (LINE_BUFFER_SIZE)
  bool line_overflow_ = false;
  std::deque<Block> planner_;
  std::optional<Active> active_;
  bool alarm_ = false, critical_ = false, held_ = false, sync_wait_ = false, in_contact_ = false;
  bool absolute_ = true, inches_ = false;
  int motion_mode_ = 0;        ///< G number times ten
  double feed_ = 0;            ///< mm/min
  Vec3 planned_;               ///< where the last queued block ends
  Vec3 last_probe_;
  bool last_probe_success_ = false;
};

}  // namespace

drivers::Result<void> run_grbl_emulator(Machine& machine, const GrblEmulatorOptions& options,
                                        std::shared_ptr<spdlog::logger> log, const std::atomic<bool>& stop) {
  if (!(options.time_scale > 0)) return drivers::make_error(DeviceError::rejected, "time scale must be positive");
  if (!log) log = spdlog::default_logger();
  auto control = options.control ? options.control : std::make_shared<EmulatorControl>();
  asio::io_context io;
  Firmware firmware(io, machine, options, log, control);
  auto endpoint = firmware.start();
  if (!endpoint) return endpoint.error();
  log->info("grbl emulator: serving on {}", *endpoint);
  if (options.on_ready) options.on_ready(*endpoint);
  run_until_stopped(io, stop, [&] { firmware.tick(); }, [&] { firmware.shutdown(); });
  return {};
}

}  // namespace lamina::sim
