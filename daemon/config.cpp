#include "daemon/config.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <fstream>
#include <functional>
#include <iterator>
#include <limits>
#include <map>
#include <set>
#include <sstream>
#include <vector>

#include <toml++/toml.h>

#include "daemon/logging.hpp"
#include "daemon/plane_frame.hpp"
#include "sim/fault_spec.hpp"
#include "sim/part_spec.hpp"

namespace lamina::daemon {

ConfigError::ConfigError(std::string file, std::size_t line, std::string option, std::string problem,
                         bool beyond_machine)
    : std::runtime_error(file + (line ? ":" + std::to_string(line) : std::string()) + ": " +
                         (option.empty() ? std::string() : option + ": ") + problem),
      file_(std::move(file)), option_(std::move(option)), problem_(std::move(problem)), line_(line),
      beyond_machine_(beyond_machine) {}

const char* to_string(DriverKind d) noexcept {
  switch (d) {
    case DriverKind::sim: return "sim";
    case DriverKind::grbl: return "grbl";
    case DriverKind::modbus: return "modbus";
    case DriverKind::arm: return "arm";
    case DriverKind::ippdme: return "ippdme";
  }
  return "?";
}
const char* to_string(ModbusTransport t) noexcept { return t == ModbusTransport::tcp ? "tcp" : "rtu"; }
const char* to_string(ScanStrategy s) noexcept {
  switch (s) {
    case ScanStrategy::contour_follow: return "contour-follow";
    case ScanStrategy::radial: return "radial";
    case ScanStrategy::trace: return "trace";
  }
  return "?";
}

namespace {

std::size_t edit_distance(std::string_view a, std::string_view b) {
  // Optimal string alignment distance: a swap of two neighbours counts one.
  std::vector<std::vector<std::size_t>> d(a.size() + 1, std::vector<std::size_t>(b.size() + 1));
  for (std::size_t i = 0; i <= a.size(); ++i) d[i][0] = i;
  for (std::size_t j = 0; j <= b.size(); ++j) d[0][j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i)
    for (std::size_t j = 1; j <= b.size(); ++j) {
      d[i][j] = std::min({d[i - 1][j] + 1, d[i][j - 1] + 1, d[i - 1][j - 1] + (a[i - 1] == b[j - 1] ? 0 : 1)});
      if (i > 1 && j > 1 && a[i - 1] == b[j - 2] && a[i - 2] == b[j - 1]) d[i][j] = std::min(d[i][j], d[i - 2][j - 2] + 1);
    }
  return d[a.size()][b.size()];
}

/// " (did you mean 'x'?)" when one candidate is close, else "".
template <class Range>
std::string did_you_mean(std::string_view word, const Range& candidates) {
  std::string best;
  std::size_t best_distance = std::numeric_limits<std::size_t>::max();
  const std::size_t limit = std::max<std::size_t>(1, std::min<std::size_t>(3, word.size() / 3));
  for (const auto& c : candidates) {
    // Lengths further apart than the limit cannot be within it: a huge name
    // posted by a client costs no distance table at all.
    const std::string_view candidate(c);
    const std::size_t apart = word.size() > candidate.size() ? word.size() - candidate.size() : candidate.size() - word.size();
    if (apart > limit) continue;
    const std::size_t d = edit_distance(word, candidate);
    if (d < best_distance) best_distance = d, best = c;
  }
  if (best.empty() || best_distance > limit) return "";
  return " (did you mean '" + best + "'?)";
}

std::string format_number(double v) {
  std::ostringstream out;
  out << v;
  return out.str();
}

std::size_t line_of(const toml::node& node) { return node.source().begin.line; }

/// One TOML table being read: remembers which keys were asked for, so the
/// rest can be reported as unknown.
class Table {
public:
  Table(const std::string& file, const toml::table* table, std::string name, std::size_t fallback_line,
        const std::map<std::string, std::size_t>* key_lines = nullptr)
      : file_(file), table_(table), name_(std::move(name)),
        line_(table && line_of(*table) ? line_of(*table) : fallback_line), key_lines_(key_lines) {}

  bool present() const noexcept { return table_ != nullptr; }
  bool has(std::string_view key) const { return table_ && table_->contains(key); }
  std::size_t line() const noexcept { return line_; }
  const std::string& name() const noexcept { return name_; }
  std::string option(std::string_view key) const { return name_ + "." + std::string(key); }
  std::size_t line_of_key(std::string_view key) const {
    if (const toml::node* n = table_ ? table_->get(key) : nullptr; n && line_of(*n)) return line_of(*n);
    if (key_lines_)  // a table built from a JSON plan: the lines of its body
      if (const auto it = key_lines_->find(std::string(key)); it != key_lines_->end()) return it->second;
    return line_;
  }

  [[noreturn]] void fail(std::string_view key, const std::string& problem) const {
    throw ConfigError(file_, line_of_key(key), option(key), problem);
  }
  /// A value this machine cannot reach (see ConfigError::beyond_machine).
  [[noreturn]] void fail_beyond_machine(std::string_view key, const std::string& problem) const {
    throw ConfigError(file_, line_of_key(key), option(key), problem, true);
  }
  [[noreturn]] void fail_table(const std::string& problem) const { throw ConfigError(file_, line_, name_, problem); }

  const toml::node* get(std::string_view key) {
    known_.insert(std::string(key));
    return table_ ? table_->get(key) : nullptr;
  }

  Table sub(std::string_view key) {
    const toml::node* n = get(key);
    if (n && !n->is_table()) fail(key, "must be a table ([" + option(key) + "])");
    return Table(file_, n ? n->as_table() : nullptr, option(key), line_);
  }

  double number(std::string_view key, double fallback) {
    const toml::node* n = get(key);
    if (!n) return fallback;
    return to_number(*n, key);
  }

  double to_number(const toml::node& n, std::string_view key) const {
    double value = 0;
    if (auto i = n.as_integer()) value = static_cast<double>(i->get());
    else if (auto f = n.as_floating_point()) value = f->get();
    else fail(key, std::string("must be a number, not a ") + type_name(n));
    if (!std::isfinite(value)) fail(key, "must be a finite number");
    return value;
  }

  std::int64_t integer(std::string_view key, std::int64_t fallback, std::int64_t lo, std::int64_t hi) {
    const toml::node* n = get(key);
    if (!n) return fallback;
    auto i = n->as_integer();
    if (!i) fail(key, std::string("must be an integer, not a ") + type_name(*n));
    const std::int64_t v = i->get();
    if (v < lo || v > hi)
      fail(key, "must be in [" + std::to_string(lo) + ", " + std::to_string(hi) + "] (got " + std::to_string(v) + ")");
    return v;
  }

  bool boolean(std::string_view key, bool fallback) {
    const toml::node* n = get(key);
    if (!n) return fallback;
    auto b = n->as_boolean();
    if (!b) fail(key, std::string("must be true or false, not a ") + type_name(*n));
    return b->get();
  }

  std::string string(std::string_view key, std::string fallback, bool allow_empty = false) {
    const toml::node* n = get(key);
    if (!n) return fallback;
    auto s = n->as_string();
    if (!s) fail(key, std::string("must be a string, not a ") + type_name(*n));
    if (!allow_empty && s->get().empty()) fail(key, "must not be empty");
    return s->get();
  }

  template <std::size_t N>
  std::array<double, N> vector(std::string_view key, std::array<double, N> fallback) {
    const toml::node* n = get(key);
    if (!n) return fallback;
    auto a = n->as_array();
    if (!a || a->size() != N) fail(key, "must be an array of " + std::to_string(N) + " numbers");
    std::array<double, N> out{};
    for (std::size_t i = 0; i < N; ++i) out[i] = to_number(*a->get(i), key);
    return out;
  }

  /// One of `choices`; returns its index.
  template <std::size_t N>
  std::size_t choice(std::string_view key, std::size_t fallback, const std::array<std::string, N>& choices) {
    const toml::node* n = get(key);
    if (!n) return fallback;
    auto s = n->as_string();
    if (!s) fail(key, std::string("must be a string, not a ") + type_name(*n));
    for (std::size_t i = 0; i < N; ++i)
      if (choices[i] == s->get()) return i;
    std::string list;
    for (const auto& c : choices) list += (list.empty() ? "" : " | ") + c;
    fail(key, "unknown value '" + s->get() + "' (" + list + ")" + did_you_mean(s->get(), choices));
  }

  /// Every key not asked for is an error.
  void reject_unknown() const {
    if (!table_) return;
    for (const auto& [key, node] : *table_) {
      const std::string k(key.str());
      if (known_.count(k)) continue;
      // A TOML node's own line, or (a posted plan) the line of its key in the body.
      throw ConfigError(file_, line_of_key(k), option(k), "unknown option" + did_you_mean(k, known_));
    }
  }

  static const char* type_name(const toml::node& n) {
    switch (n.type()) {
      case toml::node_type::table: return "table";
      case toml::node_type::array: return "array";
      case toml::node_type::string: return "string";
      case toml::node_type::integer: return "integer";
      case toml::node_type::floating_point: return "float";
      case toml::node_type::boolean: return "boolean";
      case toml::node_type::date: return "date";
      case toml::node_type::time: return "time";
      case toml::node_type::date_time: return "date-time";
      default: return "value";
    }
  }

private:
  const std::string& file_;
  const toml::table* table_;
  std::string name_;
  std::size_t line_;
  const std::map<std::string, std::size_t>* key_lines_;
  std::set<std::string> known_;
};

double checked(Table& t, std::string_view key, double value, bool ok, const std::string& rule) {
  if (!ok) t.fail(key, "must be " + rule + " (got " + format_number(value) + ")");
  return value;
}
double positive(Table& t, std::string_view key, double fallback) {
  const double v = t.number(key, fallback);
  return checked(t, key, v, v > 0, "> 0");
}
double non_negative(Table& t, std::string_view key, double fallback) {
  const double v = t.number(key, fallback);
  return checked(t, key, v, v >= 0, ">= 0");
}
double in_range(Table& t, std::string_view key, double fallback, double lo, double hi) {
  const double v = t.number(key, fallback);
  return checked(t, key, v, v >= lo && v <= hi, "in [" + format_number(lo) + ", " + format_number(hi) + "]");
}

std::filesystem::path resolve(const std::filesystem::path& base, const std::string& path) {
  const std::filesystem::path p(path);
  return (p.is_absolute() ? p : base / p).lexically_normal();
}

void read_listen(Table& t, DaemonConfig& out) {
  const std::string listen = t.string("listen", out.listen_host + ":" + std::to_string(out.listen_port));
  const auto colon = listen.rfind(':');
  if (colon == std::string::npos || colon == 0 || colon + 1 == listen.size())
    t.fail("listen", "must be HOST:PORT, e.g. \"127.0.0.1:8470\" (got \"" + listen + "\")");
  std::string host = listen.substr(0, colon);
  if (host.size() >= 2 && host.front() == '[' && host.back() == ']') host = host.substr(1, host.size() - 2);
  if (host.empty() || host.find_first_of(" \t[]") != std::string::npos)
    t.fail("listen", "bad host '" + host + "' (must be HOST:PORT)");
  const std::string port = listen.substr(colon + 1);
  unsigned long value = 0;
  // Port 0 asks the system for a free port (tests, several daemons on one host);
  // laminad logs the one it got.
  if (port.size() > 5 || port.find_first_not_of("0123456789") != std::string::npos ||
      (value = std::stoul(port)) > 65535)
    t.fail("listen", "port '" + port + "' must be a number in [0, 65535] (0: any free port)");
  out.listen_host = host;
  out.listen_port = static_cast<std::uint16_t>(value);
}

void read_serial(Table& t, SerialConfig& out, const std::filesystem::path& base) {
  const std::string device = t.string("device", out.device);
  out.device = device.rfind("/dev/", 0) == 0 ? device : resolve(base, device).string();
  static constexpr std::array<std::int64_t, 12> k_bauds{1200, 2400, 4800, 9600, 19200, 38400,
                                                         57600, 115200, 230400, 250000, 460800, 921600};
  const auto baud = t.integer("baud", out.baud, 1, 4000000);
  if (std::find(k_bauds.begin(), k_bauds.end(), baud) == k_bauds.end())
    t.fail("baud", "unsupported baud rate " + std::to_string(baud) +
                       " (1200 2400 4800 9600 19200 38400 57600 115200 230400 250000 460800 921600)");
  out.baud = static_cast<unsigned>(baud);
  out.data_bits = static_cast<unsigned>(t.integer("data_bits", out.data_bits, 7, 8));
  out.parity = "NEO"[t.choice<3>("parity", 0, {"N", "E", "O"})];
  out.stop_bits = static_cast<unsigned>(t.integer("stop_bits", out.stop_bits, 1, 2));
  t.reject_unknown();
}

void read_registers(Table& t, ModbusRegisterMap& map) {
  struct Entry {
    const char* key;
    std::uint16_t* address;
    int width;
    bool holding;
  };
  const std::array<Entry, 15> entries{{
      {"target_x", &map.target_x, 2, true}, {"target_y", &map.target_y, 2, true},
      {"target_z", &map.target_z, 2, true}, {"feed", &map.feed, 1, true},
      {"mode", &map.mode, 1, true},         {"command", &map.command, 1, true},
      {"status", &map.status, 1, false},    {"alarm_code", &map.alarm_code, 1, false},
      {"move_sequence", &map.move_sequence, 1, false},
      {"actual_x", &map.actual_x, 2, false}, {"actual_y", &map.actual_y, 2, false},
      {"actual_z", &map.actual_z, 2, false}, {"touch_x", &map.touch_x, 2, false},
      {"touch_y", &map.touch_y, 2, false},   {"touch_z", &map.touch_z, 2, false},
  }};
  for (const auto& e : entries)
    *e.address = static_cast<std::uint16_t>(t.integer(e.key, *e.address, 0, 65536 - e.width));
  for (std::size_t i = 0; i < entries.size(); ++i)
    for (std::size_t j = 0; j < i; ++j) {
      const auto& a = entries[i];
      const auto& b = entries[j];
      if (a.holding != b.holding) continue;
      if (*a.address < *b.address + b.width && *b.address < *a.address + a.width)
        t.fail(a.key, std::string(a.holding ? "holding" : "input") + " register " + std::to_string(*a.address) +
                          " overlaps " + t.option(b.key) + " (" + std::to_string(*b.address) + ")");
    }
  map.counts_per_mm = positive(t, "counts_per_mm", map.counts_per_mm);
  map.feed_counts_per_mm_per_min = positive(t, "feed_counts_per_mm_per_min", map.feed_counts_per_mm_per_min);
  t.reject_unknown();
}

void read_ippdme(Table& t, IppdmeConfig& out) {
  out.host = t.string("host", out.host);
  out.port = static_cast<std::uint16_t>(t.integer("port", out.port, 1, 65535));
  out.tool = t.string("tool", out.tool, true);
  out.connect_timeout_s = in_range(t, "connect_timeout_s", out.connect_timeout_s, 0.01, 600);
  out.reply_timeout_s = in_range(t, "reply_timeout_s", out.reply_timeout_s, 0.01, 600);
  t.reject_unknown();
}

void read_modbus(Table& t, ModbusConfig& out) {
  out.transport = static_cast<ModbusTransport>(t.choice<2>("transport", 0, {"tcp", "rtu"}));
  out.host = t.string("host", out.host);
  out.port = static_cast<std::uint16_t>(t.integer("port", out.port, 1, 65535));
  out.unit = static_cast<int>(t.integer("unit", out.unit, 1, 247));
  Table registers = t.sub("registers");
  read_registers(registers, out.registers);
  t.reject_unknown();
}

}  // namespace

namespace {

std::array<double, 2> level_range(const drivers::Envelope& e, const Vec3& n) {
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  for (int i = 0; i < 8; ++i) {
    const Vec3 corner{(i & 1) ? e.max.x : e.min.x, (i & 2) ? e.max.y : e.min.y, (i & 4) ? e.max.z : e.min.z};
    const double c = dot(corner, n);
    lo = std::min(lo, c), hi = std::max(hi, c);
  }
  return {lo, hi};
}

/// Bounding box of the envelope in the plane frame (u, v).
std::array<double, 4> plane_box(const drivers::Envelope& e, const PlaneFrame& f) {
  double lo_u = std::numeric_limits<double>::infinity(), hi_u = -lo_u, lo_v = lo_u, hi_v = hi_u;
  for (int i = 0; i < 8; ++i) {
    const Vec3 corner{(i & 1) ? e.max.x : e.min.x, (i & 2) ? e.max.y : e.min.y, (i & 4) ? e.max.z : e.min.z};
    const auto q = f.to_plane(corner);
    lo_u = std::min(lo_u, q.x), hi_u = std::max(hi_u, q.x), lo_v = std::min(lo_v, q.y), hi_v = std::max(hi_v, q.y);
  }
  return {lo_u, lo_v, hi_u, hi_v};
}

void read_machine(Table& t, Config& config, const std::filesystem::path& base) {
  MachineConfig& m = config.machine;
  m.kind = static_cast<drivers::MachineKind>(t.choice<2>("kind", 0, {"table", "arm"}));
  m.driver = static_cast<DriverKind>(t.choice<5>("driver", 0, {"sim", "grbl", "modbus", "arm", "ippdme"}));
  const auto lo = t.vector<3>("envelope_min", {m.envelope.min.x, m.envelope.min.y, m.envelope.min.z});
  const auto hi = t.vector<3>("envelope_max", {m.envelope.max.x, m.envelope.max.y, m.envelope.max.z});
  for (int axis = 0; axis < 3; ++axis)
    if (!(lo[axis] < hi[axis]))
      t.fail("envelope_max", std::string("must exceed envelope_min on ") + "XYZ"[axis] + " (min " +
                                 format_number(lo[axis]) + ", max " + format_number(hi[axis]) + ")");
  m.envelope = {{lo[0], lo[1], lo[2]}, {hi[0], hi[1], hi[2]}};
  m.travel_feed_mm_per_min = in_range(t, "travel_feed", m.travel_feed_mm_per_min, 1, 100000);
  m.clearance_z = t.number("clearance_z", m.clearance_z);
  if (m.clearance_z < lo[2] || m.clearance_z > hi[2])
    t.fail("clearance_z", "must lie inside the envelope's Z range [" + format_number(lo[2]) + ", " +
                              format_number(hi[2]) + "] (got " + format_number(m.clearance_z) + ")");
  m.timeout_s = in_range(t, "timeout_s", m.timeout_s, 0.01, 3600);
  m.home_on_start = t.boolean("home_on_start", m.home_on_start);

  if (m.driver == DriverKind::arm && m.kind != drivers::MachineKind::arm)
    t.fail("driver", "driver \"arm\" needs kind = \"arm\"");
  if (m.kind == drivers::MachineKind::arm && m.driver != DriverKind::arm && m.driver != DriverKind::sim)
    t.fail("kind", std::string("an arm is driven by driver \"arm\" or \"sim\", not \"") + to_string(m.driver) + "\"");

  Table serial = t.sub("serial");
  Table modbus = t.sub("modbus");
  Table ippdme = t.sub("ippdme");
  read_serial(serial, m.serial, base);
  read_modbus(modbus, m.modbus);
  read_ippdme(ippdme, m.ippdme);
  const bool needs_serial = m.driver == DriverKind::grbl || m.driver == DriverKind::arm ||
                            (m.driver == DriverKind::modbus && m.modbus.transport == ModbusTransport::rtu);
  if (needs_serial && !serial.present())
    throw ConfigError(config.source.string(), t.line_of_key("driver"), "machine.serial",
                      std::string("driver \"") + to_string(m.driver) +
                          (m.driver == DriverKind::modbus ? "\" over rtu" : "\"") +
                          " needs a [machine.serial] table with the device");
  t.reject_unknown();
}

void read_probe(Table& t, ProbeConfig& p) {
  p.stylus_radius = in_range(t, "stylus_radius", p.stylus_radius, 0, 50);
  p.approach = in_range(t, "approach", p.approach, 0.01, 500);
  p.search = in_range(t, "search", p.search, 0.01, 500);
  p.retract = in_range(t, "retract", p.retract, 0.01, 500);
  p.touch_feed_mm_per_min = in_range(t, "touch_feed", p.touch_feed_mm_per_min, 1, 100000);
  t.reject_unknown();
}

/// The [scan] table, or a plan posted to the API (then `config.scan` holds
/// the configured values, and a field the plan leaves out keeps its value).
void read_scan(Table& t, Config& config, bool plan) {
  ScanConfig& s = config.scan;
  const MachineConfig& m = config.machine;
  const auto normal = t.vector<3>("normal", {s.normal.x, s.normal.y, s.normal.z});
  const auto frame = make_plane_frame({normal[0], normal[1], normal[2]});
  if (!frame) t.fail("normal", "must be a non-zero vector");
  s.normal = frame->n;

  const auto [level_lo, level_hi] = level_range(m.envelope, s.normal);
  s.z_min = t.number("z_min", s.z_min);
  s.z_max = t.number("z_max", s.z_max);
  if (!(s.z_min < s.z_max))
    t.fail("z_max", "must exceed z_min (" + format_number(s.z_min) + " >= " + format_number(s.z_max) + ")");
  const std::string envelope_range = "[" + format_number(level_lo) + ", " + format_number(level_hi) + "]";
  if (s.z_min < level_lo) t.fail_beyond_machine("z_min", "lies outside the envelope, whose levels span " + envelope_range);
  if (s.z_max > level_hi) t.fail_beyond_machine("z_max", "lies outside the envelope, whose levels span " + envelope_range);

  const bool has_spacing = t.has("spacing"), has_levels = t.has("levels");
  if (has_spacing && has_levels) t.fail("levels", "give either scan.spacing or scan.levels, not both");
  // A plan that names neither keeps the configured one of the two.
  if (has_levels || (!has_spacing && s.levels)) {
    s.levels = static_cast<int>(t.integer("levels", s.levels.value_or(40), 2, 100000));
    s.spacing.reset();
  } else {
    s.spacing = positive(t, "spacing", s.spacing.value_or(2.0));
    s.levels.reset();
    if (*s.spacing > s.z_max - s.z_min)
      t.fail("spacing", "is larger than the range z_max - z_min = " + format_number(s.z_max - s.z_min));
    if ((s.z_max - s.z_min) / *s.spacing > 100000) t.fail("spacing", "gives more than 100000 levels");
  }
  // Both names are known, whichever of the two was read: a misspelt one
  // then gets its "did you mean" (a plan naming neither reads `levels` when
  // the config has it, so `spacing` was never asked for).
  (void)t.get("spacing");
  (void)t.get("levels");

  s.strategy = static_cast<ScanStrategy>(
      t.choice<3>("strategy", static_cast<std::size_t>(s.strategy), {"contour-follow", "radial", "trace"}));
  const bool arm = m.kind == drivers::MachineKind::arm;
  if (arm && s.strategy != ScanStrategy::trace)
    t.fail("strategy", std::string("an arm scans with strategy \"trace\", not \"") + to_string(s.strategy) + "\"");
  if (!arm && s.strategy == ScanStrategy::trace)
    t.fail("strategy", "\"trace\" is for arms (machine.kind = \"arm\"); a table uses contour-follow or radial");

  // The region defaults to the envelope seen along the normal. A plan keeps
  // the configured region, whatever normal it names, read in the plane of
  // that normal: what a `normal` line added to the file's [scan] does. (The
  // whole envelope seen along a tilted normal reaches outside the envelope
  // on the lowest levels, so LevelPlan would refuse such a plan.)
  const auto box = plane_box(m.envelope, *frame);
  const bool keep_region = plan;
  const auto rmin = t.vector<2>("region_min", keep_region ? std::array<double, 2>{s.region_min[0], s.region_min[1]}
                                                          : std::array<double, 2>{box[0], box[1]});
  const auto rmax = t.vector<2>("region_max", keep_region ? std::array<double, 2>{s.region_max[0], s.region_max[1]}
                                                          : std::array<double, 2>{box[2], box[3]});
  for (int axis = 0; axis < 2; ++axis) {
    if (!(rmin[axis] < rmax[axis]))
      t.fail("region_max", std::string("must exceed region_min on ") + "uv"[axis]);
    if (rmin[axis] < box[axis] - 1e-9)
      t.fail_beyond_machine("region_min", std::string("lies outside the envelope on ") + (s.normal.z == 1 ? "XY"[axis] : "uv"[axis]) +
                               " (envelope from " + format_number(box[axis]) + ")");
    if (rmax[axis] > box[axis + 2] + 1e-9)
      t.fail_beyond_machine("region_max", std::string("lies outside the envelope on ") + (s.normal.z == 1 ? "XY"[axis] : "uv"[axis]) +
                               " (envelope to " + format_number(box[axis + 2]) + ")");
    s.region_min[axis] = rmin[axis];
    s.region_max[axis] = rmax[axis];
  }
  const double region_size = std::min(rmax[0] - rmin[0], rmax[1] - rmin[1]);
  s.point_spacing = positive(t, "point_spacing", s.point_spacing);
  if (s.point_spacing > region_size)
    t.fail("point_spacing", "is larger than the search region (" + format_number(region_size) + " mm)");
  s.adaptive = t.boolean("adaptive", s.adaptive);
  s.max_refine_depth = static_cast<int>(t.integer("max_refine_depth", s.max_refine_depth, 0, 10));
  s.gap_factor = in_range(t, "gap_factor", s.gap_factor, 1.1, 100);
  s.outlier_distance = non_negative(t, "outlier_distance", s.outlier_distance);
  s.curvature_spacing = t.boolean("curvature_spacing", s.curvature_spacing);
  s.min_feature = positive(t, "min_feature", s.min_feature);
  if (s.min_feature > region_size)
    t.fail("min_feature", "is larger than the search region (" + format_number(region_size) + " mm)");

  // Moves between contours run at clearance_z: on a vertical sweep it must
  // clear the top level.
  if (s.normal.x == 0 && s.normal.y == 0 && s.normal.z > 0 && !(m.clearance_z > s.z_max) && plan)
    t.fail_beyond_machine("z_max", "must be below machine.clearance_z (" + format_number(s.z_max) + " >= " +
                        format_number(m.clearance_z) + "): moves between contours run at that height");
  if (s.normal.x == 0 && s.normal.y == 0 && s.normal.z > 0 && !(m.clearance_z > s.z_max))
    throw ConfigError(config.source.string(), t.line_of_key("z_max"), "machine.clearance_z",
                      "must be above scan.z_max (" + format_number(m.clearance_z) +
                          " <= " + format_number(s.z_max) + ")");
  t.reject_unknown();
}

void read_sim(Table& t, Config& config, const std::filesystem::path& base) {
  SimConfig& s = config.sim;
  config.has_sim_table = t.present();
  s.object = t.string("object", s.object);
  s.object_line = t.line_of_key("object");
  try {
    const auto spec = sim::parse_part_spec(s.object);
    if (spec.kind == sim::PartSpec::Kind::mesh_file) s.object = resolve(base, s.object).string();
  } catch (const sim::PartSpecError& e) {
    t.fail("object", e.what());
  }
  s.scale = in_range(t, "scale", s.scale, 1e-6, 1e6);
  const auto place = t.vector<3>("place", {s.place.x, s.place.y, s.place.z});
  s.place = {place[0], place[1], place[2]};
  if ((t.present() || config.machine.driver == DriverKind::sim) && !config.machine.envelope.contains(s.place))
    t.fail("place", "must lie inside the machine envelope");
  s.noise = in_range(t, "noise", s.noise, 0, 10);
  s.seed = static_cast<std::uint64_t>(t.integer("seed", 1, 0, std::numeric_limits<std::int64_t>::max()));
  s.faults = t.string("faults", s.faults, true);
  try {
    (void)sim::parse_fault_spec(s.faults);
  } catch (const sim::FaultSpecError& e) {
    t.fail("faults", e.what());
  }
  s.time_scale = in_range(t, "time_scale", s.time_scale, 0, 1e6);
  t.reject_unknown();
}

}  // namespace

Config parse_config(std::string_view text, const std::filesystem::path& source) {
  Config config;
  config.source = std::filesystem::absolute(source).lexically_normal();
  const std::string file = source.string();
  const std::filesystem::path base = config.source.parent_path();

  toml::table root;
  try {
    root = toml::parse(text, file);
  } catch (const toml::parse_error& e) {
    throw ConfigError(file, e.source().begin.line, "", std::string(e.description()));
  }

  // Top level: only the tables above.
  for (const auto& [key, node] : root) {
    static const std::set<std::string> k_tables{"daemon", "http", "auth", "machine", "probe", "scan", "sim"};
    const std::string k(key.str());
    if (!k_tables.count(k))
      throw ConfigError(file, line_of(node), k,
                        (node.is_table() ? "unknown table" : "unknown option outside any table") +
                            did_you_mean(k, k_tables));
  }
  Table top(file, &root, "", 1);
  auto section = [&](std::string_view name) {
    const toml::node* n = top.get(name);
    if (n && !n->is_table())
      throw ConfigError(file, line_of(*n), std::string(name), "must be a table ([" + std::string(name) + "])");
    return Table(file, n ? n->as_table() : nullptr, std::string(name), n ? line_of(*n) : 1);
  };

  Table daemon = section("daemon");
  read_listen(daemon, config.daemon);
  config.daemon.state_dir = resolve(base, daemon.string("state_dir", "state"));
  config.daemon.log_level = daemon.string("log_level", config.daemon.log_level);
  try {
    (void)parse_log_level(config.daemon.log_level);
  } catch (const LogLevelError& e) {
    daemon.fail("log_level", e.what());
  }
  daemon.reject_unknown();

  Table http = section("http");
  config.http.max_body_bytes = static_cast<std::size_t>(http.integer("max_body_bytes", 1 << 20, 1024, 1 << 30));
  config.http.max_header_bytes = static_cast<std::size_t>(http.integer("max_header_bytes", 16 * 1024, 1024, 1 << 20));
  config.http.max_connections = static_cast<std::size_t>(http.integer("max_connections", 64, 1, 10000));
  config.http.max_operator_connections =
      static_cast<std::size_t>(http.integer("max_operator_connections", 8, 1, 10000));
  config.http.max_unauthenticated_connections =
      static_cast<std::size_t>(http.integer("max_unauthenticated_connections", 32, 1, 10000));
  config.http.max_connections_per_address =
      static_cast<std::size_t>(http.integer("max_connections_per_address", 32, 1, 10000));
  config.http.header_timeout_s = in_range(http, "header_timeout_s", 3, 0.1, 3600);
  config.http.request_timeout_s = in_range(http, "request_timeout_s", 30, 0.1, 3600);
  config.http.idle_timeout_s = in_range(http, "idle_timeout_s", 60, 0.1, 86400);
  config.http.write_timeout_s = in_range(http, "write_timeout_s", 60, 0.1, 3600);
  config.http.event_history = static_cast<std::size_t>(http.integer("event_history", 1024, 1, 1000000));
  config.http.ws_queue_events = static_cast<std::size_t>(http.integer("ws_queue_events", 1024, 16, 1000000));
  config.http.ws_idle_timeout_s = in_range(http, "ws_idle_timeout_s", 60, 0.1, 86400);
  config.http.ws_max_incoming_bytes =
      static_cast<std::size_t>(http.integer("ws_max_incoming_bytes", 4096, 125, 1 << 20));
  http.reject_unknown();

  Table auth = section("auth");
  config.auth.tokens_file = resolve(base, auth.string("tokens_file", "tokens"));
  auth.reject_unknown();

  Table machine = section("machine");
  read_machine(machine, config, base);
  Table probe = section("probe");
  read_probe(probe, config.probe);
  Table scan = section("scan");
  read_scan(scan, config, false);
  Table sim_table = section("sim");
  read_sim(sim_table, config, base);

  return config;
}

namespace {

const char* json_type_name(const nlohmann::json& value) {
  if (value.is_object()) return "object";
  if (value.is_array()) return "array";
  if (value.is_string()) return "string";
  if (value.is_boolean()) return "boolean";
  if (value.is_number_integer()) return "integer";
  if (value.is_number()) return "number";
  return "null";
}

void add_to_array(toml::array& array, const nlohmann::json& value);

/// The JSON value `key: value` as the TOML node the [scan] reader takes.
/// Throws std::invalid_argument on what TOML has no value for (null, an
/// integer beyond 64 bits).
void add_to_table(toml::table& table, const std::string& key, const nlohmann::json& value) {
  if (value.is_number_unsigned() &&
      value.get<std::uint64_t>() > static_cast<std::uint64_t>(std::numeric_limits<std::int64_t>::max()))
    throw std::invalid_argument("is too large a number");
  if (value.is_boolean()) {
    table.insert(key, value.get<bool>());
  } else if (value.is_number_integer()) {
    table.insert(key, value.get<std::int64_t>());
  } else if (value.is_number_float()) {
    table.insert(key, value.get<double>());
  } else if (value.is_string()) {
    table.insert(key, value.get<std::string>());
  } else if (value.is_array()) {
    toml::array array;
    for (const auto& element : value) add_to_array(array, element);
    table.insert(key, std::move(array));
  } else if (value.is_object()) {
    toml::table inner;
    for (const auto& item : value.items()) add_to_table(inner, item.key(), item.value());
    table.insert(key, std::move(inner));
  } else {
    throw std::invalid_argument(std::string("must not be ") + json_type_name(value) +
                                " (leave the field out to keep the configured value)");
  }
}

void add_to_array(toml::array& array, const nlohmann::json& value) {
  if (value.is_number_unsigned() &&
      value.get<std::uint64_t>() > static_cast<std::uint64_t>(std::numeric_limits<std::int64_t>::max()))
    throw std::invalid_argument("is too large a number");
  if (value.is_boolean()) {
    array.push_back(value.get<bool>());
  } else if (value.is_number_integer()) {
    array.push_back(value.get<std::int64_t>());
  } else if (value.is_number_float()) {
    array.push_back(value.get<double>());
  } else if (value.is_string()) {
    array.push_back(value.get<std::string>());
  } else if (value.is_array()) {
    toml::array inner;
    for (const auto& element : value) add_to_array(inner, element);
    array.push_back(std::move(inner));
  } else if (value.is_object()) {
    toml::table inner;
    for (const auto& item : value.items()) add_to_table(inner, item.key(), item.value());
    array.push_back(std::move(inner));
  } else {
    throw std::invalid_argument("must not hold null");
  }
}

}  // namespace

ScanConfig apply_plan(const Config& config, const protocol::PlanRequest& plan) {
  const std::string source = k_plan_source;
  toml::table table;
  for (const auto& [key, value] : plan.fields.items()) {
    try {
      add_to_table(table, key, value);
    } catch (const std::invalid_argument& e) {
      throw ConfigError(source, plan.line_of(key), "scan." + key, e.what());
    }
  }
  Config applied = config;
  Table t(source, &table, "scan", 1, &plan.field_lines);
  read_scan(t, applied, true);
  return applied.scan;
}

Config load_config(const std::filesystem::path& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) throw ConfigError(file.string(), 0, "", "cannot read the config file");
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  Config config = parse_config(text, file);
  if (config.machine.driver == DriverKind::sim &&
      sim::parse_part_spec(config.sim.object).kind == sim::PartSpec::Kind::mesh_file &&
      !std::filesystem::is_regular_file(config.sim.object))
    throw ConfigError(file.string(), config.sim.object_line, "sim.object", "no such mesh file: " + config.sim.object);
  return config;
}

}  // namespace lamina::daemon
