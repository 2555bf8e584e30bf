#include "sim/ippdme_emulator.hpp"

#include <algorithm>
#include <boost/asio.hpp>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <deque>
#include <map>
#include <numbers>
#include <optional>
#include <random>
#include <set>
#include <spdlog/spdlog.h>
#include <stdexcept>
#include <vector>

#include "drivers/errors.hpp"
#include "drivers/ippdme_parser.hpp"
#include "sim/contour_trace.hpp"
#include "sim/part.hpp"

namespace lamina::sim {

namespace asio = boost::asio;
namespace ippdme = drivers::ippdme;
using drivers::DeviceError;
using Clock = std::chrono::steady_clock;

IppdmeQuirks parse_ippdme_quirks(const std::string& list) {
  IppdmeQuirks q;
  std::size_t start = 0;
  while (start <= list.size() && !list.empty()) {
    const auto comma = list.find(',', start);
    const std::string item = list.substr(start, comma == std::string::npos ? std::string::npos : comma - start);
    if (item == "lf") q.lf_only = true;
    else if (item == "reordered") q.reordered_fields = true;
    else if (item == "unquoted") q.unquoted_errors = true;
    else if (item == "events") q.events = true;
    else if (item == "slow-ack") q.ack_delay_ms = 20;
    else throw std::invalid_argument("unknown I++ DME quirk '" + item + "' (lf, reordered, unquoted, events, slow-ack)");
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  return q;
}

namespace {

Vec3 add(Vec3 a, Vec3 b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
Vec3 sub(Vec3 a, Vec3 b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
Vec3 mul(double s, Vec3 a) { return {s * a.x, s * a.y, s * a.z}; }
double dot(Vec3 a, Vec3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
double norm(Vec3 a) { return std::sqrt(dot(a, a)); }
Vec3 cross(Vec3 a, Vec3 b) { return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x}; }
std::string num(double v) { return ippdme::format_number(v); }

std::string point_text(Vec3 p) { return "(" + num(p.x) + ", " + num(p.y) + ", " + num(p.z) + ")"; }

/// A tool property: its value in force and its limits (mm, mm/s).
struct Property {
  double act = 0, def = 0, min = 0, max = 0;
};

struct Tool {
  std::string name;
  bool scanning = false;
  std::map<std::string, Property> properties;  ///< "PtMeasPar.Speed" -> ...
};

std::map<std::string, Property> default_properties(const MachineOptions& m) {
  const double travel_max = m.max_feed_mm_per_min / 60.0;
  auto p = [](double def, double lo, double hi) { return Property{def, def, lo, hi}; };
  return {
      {"PtMeasPar.Approach", p(2, 0, 100)},
      {"PtMeasPar.Search", p(5, 0.1, 100)},
      {"PtMeasPar.Retract", p(2, -1, 100)},
      {"PtMeasPar.Speed", p(5, 0.5, 25)},
      {"GoToPar.Speed", p(std::min(50.0, travel_max), 1, travel_max)},
      {"ScanPar.Speed", p(10, 0.5, 50)},
      {"ScanPar.Retract", p(1, 0, 100)},
  };
}

/// One committed Machine motion of a command, at `start_s` into it.
struct Segment {
  double start_s = 0;
  Motion motion;
};

/// A line to send at machine time `at_s` into the running command.
struct Timed {
  double at_s = 0;
  std::string text;  ///< marker and data, without the tag
};

/// What a command does: its lines over machine time, ending with `final`
/// ("%" or "! Error(...)") at `duration_s`.
struct Execution {
  std::vector<Timed> lines;
  std::vector<Segment> segments;
  double duration_s = 0;
  std::string final = "%";
  int final_severity = -1;  ///< >= 2: the final error puts the server in its error state
};

class Server {
public:
  Server(asio::io_context& io, Machine& machine, const IppdmeEmulatorOptions& options,
         std::shared_ptr<spdlog::logger> log, std::shared_ptr<EmulatorControl> control)
      : io_(io),
        machine_(machine),
        options_(options),
        log_(std::move(log)),
        control_(std::move(control)),
        link_(io, log_, EmulatorLink::Events{[this] { connected(); }, [this](const char* d, std::size_t n) { receive(d, n); }}),
        timer_(io),
        ack_timer_(io),
        byte_faults_(options.faults, options.seed ^ 0x1e9d5a7c3b2f4081ull),
        link_faults_(options.faults, options.time_scale) {
    for (const auto& [name, scanning] : {std::pair<const char*, bool>{"TouchProbe", false}, {"ScanProbe", true}})
      tools_.push_back(Tool{name, scanning, default_properties(machine_.options())});
  }

  drivers::Result<std::string> start() {
    return open_link(link_, *control_, "", options_.host, options_.port);
  }

  void tick() {
    apply_link_faults(link_, link_faults_, *control_, *log_, "ippdme emulator", [this] { client_gone(); });
    if (options_.quirks.events && running_ && link_.up()) {
      const auto now = Clock::now();
      if (now - last_event_ >= std::chrono::milliseconds(50)) {
        last_event_ = now;
        const Vec3 p = position_at(running_elapsed_s());
        send("E0000", "# " + point_items(p, std::nullopt, std::nullopt, {"X", "Y", "Z"}));
      }
    }
  }

  void shutdown() {
    timer_.cancel();
    ack_timer_.cancel();
    link_.take_down();
    control_->listening = false;
  }

private:
  struct Running {
    std::string tag, method;
    Execution execution;
    std::size_t next_line = 0;
    Clock::time_point started;
    std::uint64_t connection = 0;
  };

  // --- output ---------------------------------------------------------------

  bool faults_on() const { return control_->faults_enabled.load(); }

  void send(const std::string& tag, const std::string& text) {
    std::string line = tag + " " + text + (options_.quirks.lf_only ? "\n" : "\r\n");
    log_->trace("ippdme emulator >> {}", line.substr(0, line.size() - (options_.quirks.lf_only ? 1 : 2)));
    if (faults_on()) {
      // TCP's checksum guards the payload on a real network: only the tag
      // and the marker, a server's own framing, are damaged.
      byte_faults_.apply(line, 7);
      if (options_.faults.delay_ms > 0) {
        link_.send_after(std::move(line), options_.faults.delay_ms);
        return;
      }
    }
    link_.send(std::move(line));
  }

  std::string error_text(int severity, int code, const std::string& method, const std::string& text) const {
    char number[8];
    std::snprintf(number, sizeof number, "%04d", code);
    if (options_.quirks.unquoted_errors)
      return "! Error(" + std::to_string(severity) + ", " + number + ", " + method + ", " + text + ")";
    return "! Error(" + std::to_string(severity) + ", " + number + ", \"" + method + "\", \"" + text + "\")";
  }

  /// A point's items in the order the report format (or the quirk) says.
  std::string point_items(Vec3 p, std::optional<Vec3> normal, std::optional<double> radius,
                          const std::vector<std::string>& fields) const {
    std::vector<std::string> order = fields;
    if (options_.quirks.reordered_fields) {
      static const std::vector<std::string> k_quirk{"IJK", "ER", "Q", "Z", "Y", "X"};
      order.clear();
      for (const auto& f : k_quirk)
        if (std::find(fields.begin(), fields.end(), f) != fields.end()) order.push_back(f);
    }
    std::string out;
    for (const auto& f : order) {
      if (!out.empty()) out += ", ";
      if (f == "X") out += "X(" + num(p.x) + ")";
      else if (f == "Y") out += "Y(" + num(p.y) + ")";
      else if (f == "Z") out += "Z(" + num(p.z) + ")";
      else if (f == "IJK") {
        const Vec3 n = normal.value_or(Vec3{0, 0, 1});
        out += "IJK(" + num(n.x) + ", " + num(n.y) + ", " + num(n.z) + ")";
      } else if (f == "ER") out += "ER(" + num(radius.value_or(machine_.options().stylus_radius_mm)) + ")";
      else if (f == "Q") out += "Q(0)";
    }
    return out;
  }

  // --- input ----------------------------------------------------------------

  void connected() {
    ++connection_;
    awaiting_ack_.reset();
    rx_.clear();
    after_cr_ = false;
    log_->info("ippdme emulator: client connected{}", session_ ? " (a session is still open)" : "");
  }

  void client_gone() {
    // The link went down by a fault: the motion in progress stops where it is.
    awaiting_ack_.reset();
    if (running_) abort_running("link lost", false);
    queue_.clear();
    rx_.clear();
  }

  void receive(const char* data, std::size_t n) {
    std::vector<std::string> lines;
    for (std::size_t i = 0; i < n; ++i) {
      const char c = data[i];
      if (after_cr_ && c == '\n') {
        after_cr_ = false;
        continue;
      }
      after_cr_ = c == '\r';
      if (c == '\r' || c == '\n') {
        if (!rx_.empty()) lines.push_back(std::move(rx_));
        rx_.clear();
        continue;
      }
      if (rx_.size() > ippdme::k_max_line_length) continue;  // answered as an illegal line below
      rx_.push_back(c);
    }
    if (lines.size() >= 2) {
      // The reference server's rule: one command per read.
      control_->commands += lines.size();
      log_->info("ippdme emulator: {} commands in one read: protocol error", lines.size());
      send("E0000", error_text(3, 8, "", "Protocol error: " + std::to_string(lines.size()) +
                                             " commands in one read; send one command per write"));
      enter_error_state(3);
      return;
    }
    for (auto& line : lines) handle_line(line);
  }

  static bool is_event_command(const std::string& name) { return !name.empty() && name.back() == 'E'; }

  static bool allowed_in_error(const std::string& name) {
    return name == "ClearAllErrors" || name == "GetErrStatusE" || name == "GetXtdErrStatus" || name == "AbortE";
  }

  void handle_line(const std::string& line) {
    const auto n = ++control_->commands;
    log_->trace("ippdme emulator << {}", line);
    tick();  // disconnect-commands: the link goes down as command N arrives, unanswered
    if (!link_.up()) return;
    const auto& f = options_.faults;
    if (faults_on() && f.silence_after_requests && n > *f.silence_after_requests) return;
    if (line.size() > ippdme::k_max_line_length) {
      send("E0000", error_text(3, 8, "", "Protocol error: a line longer than 65536 characters"));
      enter_error_state(3);
      return;
    }
    std::string why;
    auto command = ippdme::parse_command(line, &why);
    if (!command) {
      const auto space = line.find(' ');
      const std::string tag = line.substr(0, space);
      if (tag.size() == 5 && space != std::string::npos &&
          std::all_of(tag.begin() + 1, tag.end(), [](char c) { return c >= '0' && c <= '9'; }) &&
          (tag[0] == 'E' || (tag[0] >= '0' && tag[0] <= '9'))) {
        send(tag, "&");
        send(tag, error_text(3, 502, "", "Incorrect arguments: " + why));
        enter_error_state(3);
      } else {
        send("E0000", error_text(2, 1, "", "Illegal tag in '" + line.substr(0, 20) + "'"));
        enter_error_state(2);
      }
      return;
    }
    const std::string tag = command->tag.text();
    const bool event = is_event_command(command->name);
    if (event != command->tag.event || tags_in_use_.count(tag)) {
      send(tag, error_text(2, 1, command->name, event != command->tag.event ? "Illegal tag: event commands take E tags, others not"
                                                                              : "Illegal tag: already in use"));
      enter_error_state(2);
      return;
    }
    if (awaiting_ack_) {
      // Strict pacing: a client starts a transaction only after the previous one's '&'.
      send("E0000", error_text(3, 8, command->name, "Protocol error: a command before the previous one's '&'"));
      enter_error_state(3);
      return;
    }
    if (options_.quirks.ack_delay_ms <= 0) return take(std::move(*command));
    awaiting_ack_ = std::move(*command);
    ack_timer_.expires_after(std::chrono::microseconds(static_cast<long long>(options_.quirks.ack_delay_ms * 1000)));
    ack_timer_.async_wait([this](const boost::system::error_code& ec) {
      if (ec || !awaiting_ack_) return;
      auto c = std::move(*awaiting_ack_);
      awaiting_ack_.reset();
      take(std::move(c));
    });
  }

  /// Acknowledges a command and runs it (an event command) or queues it.
  void take(ippdme::CommandLine command) {
    const std::string tag = command.tag.text();
    send(tag, "&");
    if (is_event_command(command.name)) {
      run_event(command);
      return;
    }
    if (error_severity_ >= 2 && !allowed_in_error(command.name)) {
      send(tag, error_text(2, 514, command.name, "Use ClearAllErrors to continue"));
      return;
    }
    tags_in_use_.insert(tag);
    queue_.push_back(std::move(command));
    start_next();
  }

  // --- the error state --------------------------------------------------------

  /// Severity >= 2 aborts every pending command.
  void enter_error_state(int severity) {
    error_severity_ = std::max(error_severity_, severity);
    if (running_) abort_running("Transaction aborted", true);
    for (const auto& c : queue_) {
      send(c.tag.text(), error_text(2, 6, c.name, "Transaction aborted"));
      tags_in_use_.erase(c.tag.text());
    }
    queue_.clear();
  }

  double running_elapsed_s() const {
    if (!running_) return 0;
    const double t = std::chrono::duration<double>(Clock::now() - running_->started).count() * options_.time_scale;
    return std::min(t, running_->execution.duration_s);
  }

  Vec3 position_at(double t) const {
    if (!running_) return machine_.position();
    const auto& segments = running_->execution.segments;
    for (auto it = segments.rbegin(); it != segments.rend(); ++it)
      if (t >= it->start_s) return it->motion.at(t - it->start_s);
    return segments.empty() ? machine_.position() : segments.front().motion.start;
  }

  /// Stops the running command where the machine is now; its remaining
  /// lines are not sent; `report`: it ends with error 0006.
  void abort_running(const std::string& why, bool report) {
    const double t = running_elapsed_s();
    auto& segments = running_->execution.segments;
    // Rewind the committed motions: later ones never happened, the current
    // one stops at t.
    for (auto it = segments.rbegin(); it != segments.rend(); ++it) {
      if (it->start_s >= t) machine_.interrupt(it->motion, 0);
      else {
        machine_.interrupt(it->motion, t - it->start_s);
        break;
      }
    }
    timer_.cancel();
    if (report) send(running_->tag, error_text(2, 6, running_->method, why));
    tags_in_use_.erase(running_->tag);
    running_.reset();
  }

  // --- execution ----------------------------------------------------------------

  void start_next() {
    while (!running_ && !queue_.empty()) {
      auto command = std::move(queue_.front());
      queue_.pop_front();
      const std::string tag = command.tag.text();
      const auto& f = options_.faults;
      if (faults_on() && f.alarm_at_command && !alarm_fired_ && control_->commands.load() >= *f.alarm_at_command) {
        alarm_fired_ = true;
        log_->info("ippdme emulator: fault: severity-2 error at command {}", control_->commands.load());
        tags_in_use_.erase(tag);
        send("E0000", error_text(2, 6, command.name,
                                 "Transaction aborted: drive fault (lamina-sim --fault alarm-at=" +
                                     std::to_string(*f.alarm_at_command) + ")"));
        enter_error_state(2);
        continue;
      }
      Execution e = execute(command);
      running_ = Running{tag, command.name, std::move(e), 0, Clock::now(), connection_};
      advance();
    }
  }

  /// Sends the running command's lines that are due, and its end when due.
  void advance() {
    if (!running_) return;
    const double t = running_elapsed_s();
    auto& r = *running_;
    const bool current = r.connection == connection_;
    while (r.next_line < r.execution.lines.size() && r.execution.lines[r.next_line].at_s <= t + 1e-12) {
      if (current) send(r.tag, r.execution.lines[r.next_line].text);
      ++r.next_line;
    }
    if (t + 1e-12 >= r.execution.duration_s) {
      if (current) send(r.tag, r.execution.final);
      const int severity = r.execution.final_severity;
      tags_in_use_.erase(r.tag);
      running_.reset();
      if (severity >= 2) enter_error_state(severity);
      start_next();
      return;
    }
    const double next_s = r.next_line < r.execution.lines.size()
                              ? std::min(r.execution.lines[r.next_line].at_s, r.execution.duration_s)
                              : r.execution.duration_s;
    const double wait_real_s = std::max(0.0, (next_s - t) / options_.time_scale);
    timer_.expires_after(std::chrono::microseconds(static_cast<long long>(wait_real_s * 1e6) + 1));
    timer_.async_wait([this](const boost::system::error_code& ec) {
      if (!ec) advance();
    });
  }

  void run_event(const ippdme::CommandLine& c) {
    const std::string tag = c.tag.text();
    if (c.name == "AbortE") {
      if (running_) {
        log_->info("ippdme emulator: AbortE: {} stopped", running_->method);
        enter_error_state(2);
      }
      send(tag, "%");
      return;
    }
    if (c.name == "GetErrStatusE") {
      send(tag, std::string("# ErrStatus(") + (error_severity_ >= 2 ? "1" : "0") + ")");
      send(tag, "%");
      return;
    }
    send(tag, error_text(3, 501, c.name, "Unsupported command"));
    enter_error_state(3);
  }

  Execution fail(int severity, int code, const std::string& method, const std::string& text, Execution e = {}) const {
    e.final = error_text(severity, code, method, text);
    e.final_severity = severity;
    return e;
  }

  Tool& tool() { return tools_[active_tool_]; }
  double prop(const std::string& key) { return tool().properties.at(key).act; }

  Execution execute(const ippdme::CommandLine& c) {
    const std::string& m = c.name;
    Execution e;
    if (m == "StartSession") {
      if (session_) return fail(3, 8, m, "Protocol error: a session is active; EndSession first");
      session_ = true;
      error_severity_ = -1;  // StartSession clears all errors and hints, and resets the report formats
      hint_mm_ = 0;
      density_mm_ = 0.5;
      point_fields_ = {"X", "Y", "Z"};
      scan_fields_ = {"X", "Y", "Z", "Q"};
      return e;
    }
    if (m == "EndSession") {
      if (!session_) return fail(3, 508, m, "Bad context: no session is open");
      session_ = false;
      return e;
    }
    if (m == "ClearAllErrors") {
      error_severity_ = -1;
      return e;
    }
    if (m == "GetXtdErrStatus") {
      e.lines.push_back({0, std::string("# IsHomed(") + (machine_.homed() ? "1" : "0") + ")"});
      e.lines.push_back({0, std::string("# ErrStatus(") + (error_severity_ >= 2 ? "1" : "0") + ")"});
      return e;
    }
    if (!session_) return fail(3, 508, m, "Bad context: no session; StartSession first");
    if (m == "GetDMEVersion") {
      if (options_.version == "1.3" || options_.version == "1.4") return fail(3, 501, m, "Unsupported command");
      e.lines.push_back({0, "# DMEVersion(\"" + options_.version + "\")"});
      return e;
    }
    if (m == "OnPtMeasReport" || m == "OnScanReport") return report_format(c);
    if (m == "IsHomed") {
      e.lines.push_back({0, std::string("# IsHomed(") + (machine_.homed() ? "1" : "0") + ")"});
      return e;
    }
    if (m == "Home") return home();
    if (m == "Get") return get(c);
    if (m == "GoTo") return go_to(c);
    if (m == "PtMeas") return pt_meas(c);
    if (m == "EnumTools") {
      for (const auto& t : tools_) e.lines.push_back({0, "# \"" + t.name + "\""});
      return e;
    }
    if (m == "FindTool" || m == "ChangeTool") return find_or_change_tool(c);
    if (m == "GetProp" || m == "SetProp") return property(c);
    if (m == "ScanUnknownHint" || m == "ScanUnknownDensity") return scan_hints(c);
    if (m == "ScanInPlaneEndIsSphere") return scan_in_plane(c);
    return fail(3, 501, m, "Unsupported command");
  }

  Execution report_format(const ippdme::CommandLine& c) {
    const bool point = c.name == "OnPtMeasReport";
    std::vector<std::string> fields;
    for (const auto& a : c.args) {
      static const std::set<std::string> k_point{"X", "Y", "Z", "IJK", "ER"}, k_scan{"X", "Y", "Z", "IJK", "Q"};
      const auto& known = point ? k_point : k_scan;
      if (a.kind != ippdme::Element::Kind::call || !a.args.empty() || !known.count(a.text))
        return fail(3, 509, c.name, "Bad argument: '" + a.text + "' is not a report item");
      fields.push_back(a.text);
    }
    if (fields.empty()) return fail(3, 502, c.name, "Incorrect arguments: no report items");
    (point ? point_fields_ : scan_fields_) = fields;
    return {};
  }

  /// The named axes of a command (X(x), Y(y), Z(z)); those not named keep `base`.
  std::optional<Vec3> axes(const ippdme::CommandLine& c, Vec3 base, bool& any) const {
    any = false;
    for (const auto& a : c.args) {
      if (a.kind != ippdme::Element::Kind::call || (a.text != "X" && a.text != "Y" && a.text != "Z")) continue;
      auto v = ippdme::numbers_of(a);
      if (!v || v->size() != 1) return std::nullopt;
      (a.text == "X" ? base.x : a.text == "Y" ? base.y : base.z) = (*v)[0];
      any = true;
    }
    return base;
  }

  Execution get(const ippdme::CommandLine& c) {
    std::vector<std::string> fields;
    for (const auto& a : c.args)
      if (a.kind == ippdme::Element::Kind::call && (a.text == "X" || a.text == "Y" || a.text == "Z")) fields.push_back(a.text);
    if (fields.empty()) return fail(3, 502, c.name, "Incorrect arguments: Get(X(),Y(),Z())");
    Execution e;
    e.lines.push_back({0, "# " + point_items(machine_.position(), std::nullopt, std::nullopt, fields)});
    return e;
  }

  std::optional<Execution> not_homed(const std::string& method) const {
    if (machine_.homed()) return std::nullopt;
    return fail(3, 508, method, "Bad context: the machine is not homed; Home() first");
  }

  std::optional<Execution> outside(const std::string& method, Vec3 p) const {
    if (machine_.options().envelope.contains(p)) return std::nullopt;
    return fail(3, 1008, method, "Target outside the machine volume: " + point_text(p));
  }

  Execution home() {
    Execution e;
    auto motion = machine_.home();
    if (!motion) return fail(3, 1005, "Home", "Error during home: " + motion.error().message);
    e.segments.push_back({0, *motion});
    e.duration_s = motion->duration_s;
    return e;
  }

  /// A positioning move at `speed_mm_per_s`; one that meets the part stops
  /// at the contact (`collided`).
  struct Positioning {
    std::optional<Motion> motion;
    bool collided = false;
    std::string refusal;  ///< the machine refused it outright (the shaft would hit)
  };
  Positioning position_to(Vec3 target, double speed_mm_per_s) {
    Positioning p;
    auto moved = machine_.move(target, speed_mm_per_s * 60.0);
    if (moved) {
      p.motion = *moved;
      return p;
    }
    if (moved.error().code != DeviceError::probe_in_contact) {
      p.refusal = moved.error().message;
      return p;
    }
    // The move meets the part: the probe stops the machine at the contact.
    auto stopped = machine_.probe(target, speed_mm_per_s * 60.0);
    if (stopped) {
      Motion m = *stopped;
      p.motion = m;
    }
    p.collided = true;
    return p;
  }

  Execution go_to(const ippdme::CommandLine& c) {
    if (auto e = not_homed(c.name)) return *e;
    bool any = false;
    auto target = axes(c, machine_.position(), any);
    if (!target || !any) return fail(3, 502, c.name, "Incorrect arguments: GoTo(X(x),Y(y),Z(z))");
    if (auto e = outside(c.name, *target)) return *e;
    Execution e;
    auto p = position_to(*target, prop("GoToPar.Speed"));
    if (p.motion) {
      e.segments.push_back({0, *p.motion});
      e.duration_s = p.motion->duration_s;
    }
    if (!p.refusal.empty()) return fail(3, 2504, c.name, "Collision: " + p.refusal, std::move(e));
    if (p.collided)
      return fail(2, 1001, c.name, "Illegal touch at " + point_text(machine_.position()), std::move(e));
    return e;
  }

  /// A touch as PtMeas makes it.
  struct Touch {
    Vec3 reported;  ///< the latched ball centre (with the machine's noise)
    Vec3 centre;    ///< the true one
    Vec3 normal;    ///< the surface normal at the contact
  };

  /// PtMeas's motion, appended to `e`: to the approach point, the search,
  /// and a retract (Retract >= 0: that far along IJK from the contact; < 0:
  /// back to the approach point). An error Execution when it failed.
  std::optional<Execution> touch(const std::string& method, Vec3 nominal, Vec3 n, double retract, Execution& e,
                                 Touch& out) {
    const double r = machine_.options().stylus_radius_mm;
    const Vec3 approach = add(nominal, mul(prop("PtMeasPar.Approach") + r, n));
    const Vec3 end = sub(nominal, mul(prop("PtMeasPar.Search"), n));
    if (auto error = outside(method, approach)) return error;
    if (auto error = outside(method, end)) return error;
    auto segment = [&](const Motion& motion) {
      e.segments.push_back({e.duration_s, motion});
      e.duration_s += motion.duration_s;
    };
    // 1. To the approach point, as a GoTo.
    auto to_approach = position_to(approach, prop("GoToPar.Speed"));
    if (to_approach.motion) segment(*to_approach.motion);
    if (!to_approach.refusal.empty()) return fail(3, 2504, method, "Collision: " + to_approach.refusal, std::move(e));
    if (to_approach.collided)
      return fail(2, 1001, method, "Illegal touch on the way to the approach point, at " + point_text(machine_.position()),
                  std::move(e));
    // 2. The search, at the probing speed, stopping on contact.
    auto search = machine_.probe(end, prop("PtMeasPar.Speed") * 60.0);
    if (!search) {
      if (search.error().code == DeviceError::probe_in_contact)
        return fail(2, 1001, method, "Illegal touch: the stylus is in contact at " + point_text(machine_.position()),
                    std::move(e));
      return fail(3, 2504, method, "Collision: " + search.error().message, std::move(e));
    }
    segment(*search);
    if (!search->touched) return fail(2, 1006, method, "Surface not found", std::move(e));
    // 3. Latch the ball centre; the surface normal is from the true contact.
    out.reported = search->touch_position;
    out.centre = search->false_touch ? search->end : search->contact_position;
    out.normal = n;
    if (!search->false_touch && machine_.part()) {
      const Vec3 towards = sub(out.centre, machine_.part()->closest_point(out.centre));
      if (norm(towards) > 1e-9) out.normal = mul(1.0 / norm(towards), towards);
    }
    // 4. Retract.
    const Vec3 back = retract >= 0 ? add(search->end, mul(retract, n)) : approach;
    if (norm(sub(back, machine_.position())) > 1e-9 && machine_.options().envelope.contains(back)) {
      auto retracted = position_to(back, prop("GoToPar.Speed"));
      if (retracted.motion) segment(*retracted.motion);
    }
    return std::nullopt;
  }

  Execution pt_meas(const ippdme::CommandLine& c) {
    if (auto e = not_homed(c.name)) return *e;
    bool any = false;
    auto nominal = axes(c, {}, any);
    const ippdme::Element* direction = ippdme::find_call(c.args, "IJK");
    auto n3 = direction ? ippdme::numbers_of(*direction) : std::nullopt;
    if (!nominal || !n3 || n3->size() != 3 || !ippdme::find_call(c.args, "X") || !ippdme::find_call(c.args, "Y") ||
        !ippdme::find_call(c.args, "Z"))
      return fail(3, 502, c.name, "Incorrect arguments: PtMeas(X(x),Y(y),Z(z),IJK(i,j,k))");
    const Vec3 raw{(*n3)[0], (*n3)[1], (*n3)[2]};
    const double length = norm(raw);
    if (!(length > 1e-12)) return fail(2, 1010, c.name, "Vector has no norm");
    Execution e;
    Touch t;
    if (auto error = touch(c.name, *nominal, mul(1.0 / length, raw), prop("PtMeasPar.Retract"), e, t)) return *error;
    e.lines.push_back({e.duration_s, "# " + point_items(t.reported, t.normal, machine_.options().stylus_radius_mm, point_fields_)});
    return e;
  }

  bool old_scan_form() const { return options_.version == "1.3" || options_.version == "1.4"; }

  /// ScanInPlaneEndIsSphere: an implicit PtMeas at the start (Retract 0),
  /// then the ball follows the part's section in the plane to the stop
  /// sphere, reporting a point every StepW, then retracts along the end
  /// direction by Tool.ScanPar.Retract.
  Execution scan_in_plane(const ippdme::CommandLine& c) {
    const std::string& m = c.name;
    if (auto e = not_homed(m)) return *e;
    if (!tool().scanning)
      return fail(3, 508, m, "Bad context: the tool " + tool().name + " cannot scan; ChangeTool to a scanning probe");
    const bool old_form = old_scan_form();
    std::vector<double> v;
    for (const auto& a : c.args) {
      if (a.kind != ippdme::Element::Kind::number) return fail(3, 502, m, "Incorrect arguments: numbers only");
      v.push_back(a.number);
    }
    const std::size_t want = old_form ? 17 : 21;
    if (v.size() != want)
      return fail(3, 502, m, "Incorrect arguments: " + std::to_string(v.size()) + " numbers; this server (I++ DME " +
                                 options_.version + ") takes " + std::to_string(want));
    std::size_t i = 0;
    auto vec = [&] {
      const Vec3 p{v[i], v[i + 1], v[i + 2]};
      i += 3;
      return p;
    };
    const Vec3 start = vec(), start_normal = vec();
    Vec3 plane_normal = old_form ? Vec3{} : vec();
    const Vec3 direction_point = vec();
    double step = v[i++];
    const Vec3 stop = vec();
    const double diameter = v[i++];
    const double entry = old_form ? 1.0 : v[i++];
    const Vec3 end_normal = vec();
    if (norm(start_normal) < 1e-12) return fail(2, 1010, m, "Vector has no norm: the start direction");
    if (norm(sub(direction_point, start)) < 1e-9) return fail(3, 509, m, "Bad argument: the direction point is the start point");
    if (old_form) plane_normal = cross(start_normal, sub(direction_point, start));
    if (norm(plane_normal) < 1e-12)
      return fail(old_form ? 3 : 2, old_form ? 509 : 1010, m, "the scanning plane has no normal");
    if (!(diameter > 0)) return fail(3, 509, m, "Bad argument: the stop sphere's diameter must be positive");
    if (!(entry >= 1) || entry != std::floor(entry) || entry > 1e6)
      return fail(3, 509, m, "Bad argument: n must be a whole number >= 1");
    if (step <= 0) step = density_mm_;
    if (!machine_.part()) return fail(2, 1006, m, "Surface not found");

    Execution e;
    Touch first;
    if (auto error = touch(m, start, mul(1.0 / norm(start_normal), start_normal), 0, e, first)) return *error;
    ContourTraceRequest q;
    q.start = first.centre;
    q.plane_normal = plane_normal;
    q.direction_point = direction_point;
    q.step_mm = step;
    q.radius_mm = machine_.options().stylus_radius_mm;
    q.stop_centre = stop;
    q.stop_diameter_mm = diameter;
    q.stop_entry = static_cast<int>(entry);
    q.envelope = machine_.options().envelope;
    const ContourTrace trace = trace_contour(*machine_.part(), q);

    // Machine time: along every sample at Tool.ScanPar.Speed, slower where
    // the path bends; the reported points at the time the ball passes them.
    const auto& path = trace.path;
    const auto& points = trace.points;
    const double total = trace_time_s(path, prop("ScanPar.Speed"), machine_.options().acceleration_mm_per_s2);
    double length = 0;
    for (std::size_t k = 1; k < path.size(); ++k) length += norm(sub(path[k].centre, path[k - 1].centre));
    std::vector<double> at_path(path.size(), e.duration_s);
    double so_far = 0;
    for (std::size_t k = 1; k < path.size(); ++k) {
      so_far += norm(sub(path[k].centre, path[k - 1].centre));
      at_path[k] = e.duration_s + (length > 0 ? total * so_far / length : 0);
      // Each sample to the next as a motion, so that AbortE stops it where it is.
      Motion step_motion;
      step_motion.start = path[k - 1].centre;
      step_motion.end = step_motion.planned_end = path[k].centre;
      step_motion.duration_s = at_path[k] - at_path[k - 1];
      step_motion.cruise_mm_per_s =
          step_motion.duration_s > 0 ? norm(sub(path[k].centre, path[k - 1].centre)) / step_motion.duration_s : 0;
      step_motion.acceleration_mm_per_s2 = 0;
      e.segments.push_back({at_path[k - 1], step_motion});
    }
    std::vector<double> at(points.size(), e.duration_s);
    for (std::size_t k = 0, j = 0; k < points.size(); ++k) {
      while (j + 1 < path.size() && !(path[j].centre == points[k].centre)) ++j;
      at[k] = at_path[j];
    }
    machine_.set_position(path.back().centre);
    machine_.spend_time(total);
    e.duration_s += total;

    // The samples as OnScanReport says: bare numbers, several points a line.
    const double sigma = machine_.options().noise_sigma_mm;
    std::mt19937_64 random(options_.seed ^ (0x2545f4914f6cdd1dull * ++scans_));
    auto gaussian = [&] {
      const double u1 = (static_cast<double>(random() >> 11) + 1.0) * 0x1p-53;
      const double u2 = static_cast<double>(random() >> 11) * 0x1p-53;
      return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * std::numbers::pi * u2);
    };
    constexpr std::size_t k_points_per_line = 16;
    std::string line;
    std::size_t in_line = 0;
    for (std::size_t k = 0; k < points.size(); ++k) {
      Vec3 p = points[k].centre;
      if (sigma > 0) p = add(p, Vec3{sigma * gaussian(), sigma * gaussian(), sigma * gaussian()});
      const Vec3& n = points[k].normal;
      for (const auto& field : scan_fields_) {
        if (!line.empty()) line += ",";
        if (field == "X") line += num(p.x);
        else if (field == "Y") line += num(p.y);
        else if (field == "Z") line += num(p.z);
        else if (field == "IJK") line += num(n.x) + "," + num(n.y) + "," + num(n.z);
        else if (field == "Q") line += "0";
      }
      if (++in_line == k_points_per_line || k + 1 == points.size()) {
        e.lines.push_back({at[k], "# " + line});
        line.clear();
        in_line = 0;
      }
    }
    if (!trace.stopped) {
      if (trace.left_envelope) return fail(3, 1008, m, "Target outside the machine volume: " + trace.failure, std::move(e));
      return fail(2, 1003, m, "No touch: " + trace.failure, std::move(e));
    }
    // Retract along the end direction.
    const double retract = prop("ScanPar.Retract");
    if (retract > 0 && norm(end_normal) > 1e-12) {
      const Vec3 back = add(points.back().centre, mul(retract / norm(end_normal), end_normal));
      if (machine_.options().envelope.contains(back)) {
        auto retracted = position_to(back, prop("GoToPar.Speed"));
        if (retracted.motion) {
          e.segments.push_back({e.duration_s, *retracted.motion});
          e.duration_s += retracted.motion->duration_s;
        }
      }
    }
    return e;
  }

  Execution scan_hints(const ippdme::CommandLine& c) {
    if (c.name == "ScanUnknownHint") {
      if (c.args.size() != 1 || c.args[0].kind != ippdme::Element::Kind::number || !(c.args[0].number > 0))
        return fail(3, 509, c.name, "Bad argument: ScanUnknownHint(MinRadiusOfCurvature > 0)");
      hint_mm_ = c.args[0].number;
      return {};
    }
    const ippdme::Element* dis = ippdme::find_call(c.args, "Dis");
    auto d = dis ? ippdme::numbers_of(*dis) : std::nullopt;
    if (!d || d->size() != 1 || !((*d)[0] > 0)) return fail(3, 509, c.name, "Bad argument: ScanUnknownDensity(Dis(d > 0), Angle(a))");
    density_mm_ = (*d)[0];
    return {};
  }

  Execution find_or_change_tool(const ippdme::CommandLine& c) {
    if (c.args.size() != 1 || (c.args[0].kind != ippdme::Element::Kind::string && c.args[0].kind != ippdme::Element::Kind::word))
      return fail(3, 502, c.name, "Incorrect arguments: " + c.name + "(\"name\")");
    const auto found = std::find_if(tools_.begin(), tools_.end(), [&](const Tool& t) { return t.name == c.args[0].text; });
    if (found == tools_.end()) return fail(3, 1502, c.name, "Tool not found: " + c.args[0].text);
    Execution e;
    if (c.name == "ChangeTool") {
      const auto index = static_cast<std::size_t>(found - tools_.begin());
      for (auto& [key, p] : found->properties) p.act = p.def;  // Act returns to Def on every tool change
      if (index != active_tool_) {
        active_tool_ = index;
        machine_.spend_time(k_tool_change_s);
        e.duration_s = k_tool_change_s;
      }
    }
    return e;
  }

  Execution property(const ippdme::CommandLine& c) {
    if (c.args.empty()) return fail(3, 502, c.name, "Incorrect arguments: " + c.name + "(Tool.Group.Name(...))");
    Execution e;
    for (const auto& a : c.args) {
      if (a.kind != ippdme::Element::Kind::call || !a.text.starts_with("Tool."))
        return fail(3, 509, c.name, "Bad argument: '" + a.text + "' is not a tool property");
      std::string key = a.text.substr(5);
      std::string part = "Act";
      for (const char* suffix : {".Act", ".Def", ".Min", ".Max"})
        if (key.ends_with(suffix)) {
          part = std::string(suffix + 1);
          key.resize(key.size() - 4);
        }
      auto found = tool().properties.find(key);
      if (found == tool().properties.end()) return fail(3, 509, c.name, "Bad argument: no property " + a.text);
      Property& p = found->second;
      if (c.name == "GetProp") {
        if (!a.args.empty()) return fail(3, 502, c.name, "Incorrect arguments: GetProp(" + a.text + "())");
        const double v = part == "Def" ? p.def : part == "Min" ? p.min : part == "Max" ? p.max : p.act;
        e.lines.push_back({0, "# " + a.text + "(" + num(v) + ")"});
        continue;
      }
      auto v = ippdme::numbers_of(a);
      if (part != "Act" || !v || v->size() != 1)
        return fail(3, 502, c.name, "Incorrect arguments: SetProp(" + a.text + "(value))");
      const double clamped = std::clamp((*v)[0], p.min, p.max);
      if (clamped != (*v)[0])
        e.lines.push_back({0, error_text(1, 504, c.name, "Argument out of range: " + a.text + " clamped to " + num(clamped))});
      p.act = clamped;
    }
    return e;
  }

  asio::io_context& io_;
  Machine& machine_;
  const IppdmeEmulatorOptions& options_;
  std::shared_ptr<spdlog::logger> log_;
  std::shared_ptr<EmulatorControl> control_;
  EmulatorLink link_;
  asio::steady_timer timer_;
  asio::steady_timer ack_timer_;  ///< quirks.ack_delay_ms
  std::optional<ippdme::CommandLine> awaiting_ack_;
  ByteFaults byte_faults_;
  LinkFaultSchedule link_faults_;

  std::string rx_;
  bool after_cr_ = false;
  std::uint64_t connection_ = 0;
  bool session_ = false;
  int error_severity_ = -1;
  std::deque<ippdme::CommandLine> queue_;
  std::set<std::string> tags_in_use_;
  std::optional<Running> running_;
  bool alarm_fired_ = false;
  Clock::time_point last_event_{};
  std::vector<Tool> tools_;
  std::size_t active_tool_ = 0;
  std::vector<std::string> point_fields_{"X", "Y", "Z"};
  std::vector<std::string> scan_fields_{"X", "Y", "Z", "Q"};
  double hint_mm_ = 0;      ///< ScanUnknownHint (kept; the trace needs no hint)
  double density_mm_ = 0.5; ///< ScanUnknownDensity's Dis: the step when StepW is 0
  std::uint64_t scans_ = 0;
};

}  // namespace

drivers::Result<void> run_ippdme_emulator(Machine& machine, const IppdmeEmulatorOptions& options,
                                          std::shared_ptr<spdlog::logger> log, const std::atomic<bool>& stop) {
  if (!(options.time_scale > 0)) return drivers::make_error(DeviceError::rejected, "time scale must be positive");
  if (!log) log = spdlog::default_logger();
  auto control = options.control ? options.control : std::make_shared<EmulatorControl>();
  asio::io_context io;
  Server server(io, machine, options, log, control);
  auto endpoint = server.start();
  if (!endpoint) return endpoint.error();
  log->info("ippdme emulator: serving on {} (version {})", *endpoint, options.version);
  if (options.on_ready) options.on_ready(*endpoint);
  run_until_stopped(io, stop, [&] { server.tick(); }, [&] { server.shutdown(); });
  return {};
}

}  // namespace lamina::sim
