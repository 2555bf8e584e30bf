#include "drivers/grbl_parser.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <vector>

namespace lamina::drivers::grbl {

namespace {

bool parse_double(std::string_view s, double& out) {
  if (s.empty()) return false;
  if (s.front() == '+') s.remove_prefix(1);
  const auto [ptr, ec] = std::from_chars(s.data(), s.data() + s.size(), out);
  return ec == std::errc() && ptr == s.data() + s.size() && std::isfinite(out);
}

bool parse_int(std::string_view s, int& out) {
  if (s.empty() || s.size() > 9) return false;
  const auto [ptr, ec] = std::from_chars(s.data(), s.data() + s.size(), out);
  return ec == std::errc() && ptr == s.data() + s.size();
}

std::vector<std::string_view> split(std::string_view s, char separator) {
  std::vector<std::string_view> parts;
  for (;;) {
    const auto at = s.find(separator);
    parts.push_back(s.substr(0, at));
    if (at == std::string_view::npos) return parts;
    s.remove_prefix(at + 1);
  }
}

bool parse_vec3(std::string_view s, Vec3& out) {
  const auto parts = split(s, ',');
  // GRBL reports as many axes as it is built for; Lamina's tables have 3 (extra ones are ignored).
  if (parts.size() < 3 || parts.size() > 6) return false;
  double v[3];
  for (int i = 0; i < 3; ++i)
    if (!parse_double(parts[static_cast<std::size_t>(i)], v[i])) return false;
  for (std::size_t i = 3; i < parts.size(); ++i) {
    double ignored;
    if (!parse_double(parts[i], ignored)) return false;
  }
  out = {v[0], v[1], v[2]};
  return true;
}

std::optional<Message> parse_status(std::string_view body) {
  // body: Idle|MPos:1.000,2.000,3.000|FS:0,0
  Message m;
  m.kind = MessageKind::status;
  auto& st = m.status;
  const auto fields = split(body, '|');
  {
    std::string_view state = fields[0];
    const auto colon = state.find(':');
    if (colon != std::string_view::npos) {
      if (!parse_int(state.substr(colon + 1), st.substate)) return std::nullopt;
      state = state.substr(0, colon);
    }
    const auto s = machine_state_from(state);
    if (!s) return std::nullopt;
    st.state = *s;
  }
  Vec3 wpos, wco;
  bool has_wpos = false, has_wco = false;
  for (std::size_t i = 1; i < fields.size(); ++i) {
    const auto f = fields[i];
    const auto colon = f.find(':');
    if (colon == std::string_view::npos || colon == 0) return std::nullopt;
    const auto key = f.substr(0, colon), value = f.substr(colon + 1);
    if (key == "MPos") {
      if (!parse_vec3(value, st.machine_position)) return std::nullopt;
      st.has_machine_position = true;
    } else if (key == "WPos") {
      if (!parse_vec3(value, wpos)) return std::nullopt;
      has_wpos = true;
    } else if (key == "WCO") {
      if (!parse_vec3(value, wco)) return std::nullopt;
      has_wco = true;
    } else if (key == "FS" || key == "F") {
      const auto parts = split(value, ',');
      if (parts.size() > 2 || !parse_double(parts[0], st.feed_mm_per_min)) return std::nullopt;
      if (parts.size() == 2 && !parse_double(parts[1], st.spindle_rpm)) return std::nullopt;
    } else if (key == "Bf") {
      const auto parts = split(value, ',');
      if (parts.size() != 2 || !parse_int(parts[0], st.planner_blocks_free) || !parse_int(parts[1], st.rx_bytes_free))
        return std::nullopt;
    } else if (key == "Pn") {
      st.probe_pin = value.find('P') != std::string_view::npos;
    }
    // Ln, Ov, A and future fields: accepted and ignored.
  }
  if (!st.has_machine_position && has_wpos && has_wco) {
    st.machine_position = {wpos.x + wco.x, wpos.y + wco.y, wpos.z + wco.z};
    // Two finite numbers can add up to infinity (WPos:1e308 + WCO:1e308):
    // no machine is there, so the report is garbage, not a position.
    if (!std::isfinite(st.machine_position.x) || !std::isfinite(st.machine_position.y) ||
        !std::isfinite(st.machine_position.z))
      return std::nullopt;
    st.has_machine_position = true;
  }
  return m;
}

std::optional<Message> parse_bracket(std::string_view body) {
  // body: PRB:1.000,2.000,3.000:1 | MSG:text | GC:... | VER:... | HLP:... | G54:...
  const auto colon = body.find(':');
  if (colon == std::string_view::npos || colon == 0) return std::nullopt;
  const auto tag = body.substr(0, colon), rest = body.substr(colon + 1);
  Message m;
  if (tag == "PRB") {
    const auto last = rest.rfind(':');
    if (last == std::string_view::npos) return std::nullopt;
    const auto flag = rest.substr(last + 1);
    if (flag != "0" && flag != "1") return std::nullopt;
    if (!parse_vec3(rest.substr(0, last), m.probe_position)) return std::nullopt;
    m.kind = MessageKind::probe;
    m.probe_success = flag == "1";
    return m;
  }
  for (char c : tag)
    if (!((c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '.')) return std::nullopt;
  m.kind = tag == "MSG" ? MessageKind::feedback : MessageKind::info;
  m.tag = std::string(tag);
  m.text = std::string(rest);
  return m;
}

}  // namespace

const char* to_string(MachineState s) noexcept {
  switch (s) {
    case MachineState::idle: return "Idle";
    case MachineState::run: return "Run";
    case MachineState::hold: return "Hold";
    case MachineState::jog: return "Jog";
    case MachineState::alarm: return "Alarm";
    case MachineState::door: return "Door";
    case MachineState::check: return "Check";
    case MachineState::home: return "Home";
    case MachineState::sleep: return "Sleep";
  }
  return "?";
}

std::optional<MachineState> machine_state_from(std::string_view w) noexcept {
  static constexpr MachineState all[] = {MachineState::idle,  MachineState::run,   MachineState::hold,
                                         MachineState::jog,   MachineState::alarm, MachineState::door,
                                         MachineState::check, MachineState::home,  MachineState::sleep};
  for (auto s : all)
    if (w == to_string(s)) return s;
  return std::nullopt;
}

std::optional<Message> parse_line(std::string_view line) {
  if (line.empty()) return std::nullopt;
  Message m;
  if (line == "ok") return m;
  if (line.starts_with("error:")) {
    if (!parse_int(line.substr(6), m.code) || m.code < 0) return std::nullopt;
    m.kind = MessageKind::error;
    return m;
  }
  if (line.starts_with("ALARM:")) {
    if (!parse_int(line.substr(6), m.code) || m.code < 0) return std::nullopt;
    m.kind = MessageKind::alarm;
    return m;
  }
  if (line.front() == '<') {
    if (line.back() != '>' || line.size() < 3) return std::nullopt;
    return parse_status(line.substr(1, line.size() - 2));
  }
  if (line.front() == '[') {
    if (line.back() != ']' || line.size() < 3) return std::nullopt;
    return parse_bracket(line.substr(1, line.size() - 2));
  }
  if (line.starts_with("Grbl ")) {
    auto rest = line.substr(5);
    const auto space = rest.find(' ');
    const auto version = rest.substr(0, space);
    if (version.empty() || !(version.front() >= '0' && version.front() <= '9')) return std::nullopt;
    m.kind = MessageKind::banner;
    m.tag = "Grbl";
    m.text = std::string(version);
    return m;
  }
  if (line.front() == '$') {
    const auto eq = line.find('=');
    if (eq == std::string_view::npos) return std::nullopt;
    if (!parse_int(line.substr(1, eq - 1), m.code) || m.code < 0) return std::nullopt;
    if (!parse_double(line.substr(eq + 1), m.value)) return std::nullopt;
    m.kind = MessageKind::setting;
    return m;
  }
  return std::nullopt;
}

void ReplyParser::reset() noexcept {
  line_.clear();
  overlong_ = false;
}

ParseResult ReplyParser::parse(const char* begin, const char* end, Message& out) {
  const char* p = begin;
  while (p != end) {
    const char* newline = std::find(p, end, '\n');
    const std::size_t room = k_max_line_length + 1 - std::min(line_.size(), k_max_line_length + 1);
    const std::size_t take = std::min<std::size_t>(static_cast<std::size_t>(newline - p), room);
    line_.append(p, take);
    if (static_cast<std::size_t>(newline - p) > take) overlong_ = true;
    if (newline == end) return {ParseStatus::need_more, static_cast<std::size_t>(end - begin)};
    p = newline + 1;
    std::string_view line = line_;
    while (!line.empty() && (line.back() == '\r' || line.back() == ' ')) line.remove_suffix(1);
    if (line.size() > k_max_line_length) overlong_ = true;
    const bool overlong = overlong_;
    if (line.empty() && !overlong) {  // blank line (GRBL sends one before its banner)
      reset();
      continue;
    }
    auto message = overlong ? std::nullopt : parse_line(line);
    const auto consumed = static_cast<std::size_t>(p - begin);
    if (!message) {
      bad_line_ = std::string(line.substr(0, 80));
      reset();
      return {ParseStatus::bad, consumed};
    }
    out = std::move(*message);
    reset();
    return {ParseStatus::complete, consumed};
  }
  return {ParseStatus::need_more, static_cast<std::size_t>(end - begin)};
}

const char* grbl_error_meaning(int code) noexcept {
  switch (code) {
    case 1: return "G-code words consist of a letter and a value. Letter was not found.";
    case 2: return "Numeric value format is not valid or missing an expected value.";
    case 3: return "Grbl '$' system command was not recognized or supported.";
    case 4: return "Negative value received for an expected positive value.";
    case 5: return "Homing cycle is not enabled via settings.";
    case 6: return "Minimum step pulse time must be greater than 3usec.";
    case 7: return "EEPROM read failed. Reset and restored to default values.";
    case 8: return "Grbl '$' command cannot be used unless Grbl is IDLE.";
    case 9: return "G-code locked out during alarm or jog state.";
    case 10: return "Soft limits cannot be enabled without homing also enabled.";
    case 11: return "Max characters per line exceeded. Line was not processed and executed.";
    case 12: return "Grbl '$' setting value exceeds the maximum step rate supported.";
    case 13: return "Safety door detected as opened and door state initiated.";
    case 14: return "Build info or startup line exceeded EEPROM line length limit.";
    case 15: return "Jog target exceeds machine travel. Command ignored.";
    case 16: return "Jog command with no '=' or contains prohibited g-code.";
    case 17: return "Laser mode requires PWM output.";
    case 20: return "Unsupported or invalid g-code command found in block.";
    case 21: return "More than one g-code command from same modal group found in block.";
    case 22: return "Feed rate has not yet been set or is undefined.";
    case 23: return "G-code command in block requires an integer value.";
    case 24: return "Two G-code commands that both require the use of the XYZ axis words were detected in the block.";
    case 25: return "A G-code word was repeated in the block.";
    case 26: return "A G-code command implicitly or explicitly requires XYZ axis words in the block, but none were detected.";
    case 27: return "N line number value is not within the valid range of 1 - 9,999,999.";
    case 28: return "A G-code command was sent, but is missing some required P or L value words in the line.";
    case 29: return "Grbl supports six work coordinate systems G54-G59. G59.1, G59.2, and G59.3 are not supported.";
    case 30: return "The G53 G-code command requires either a G0 seek or G1 feed motion mode to be active.";
    case 31: return "There are unused axis words in the block and G80 motion mode cancel is active.";
    case 32: return "A G2 or G3 arc was commanded but there are no XYZ axis words in the selected plane to trace the arc.";
    case 33: return "The motion command has an invalid target (G38.x: the probe target is the current position).";
    case 34: return "A G2 or G3 arc, traced with the radius definition, had a mathematical error when computing the arc geometry.";
    case 35: return "A G2 or G3 arc, traced with the offset definition, is missing the IJK offset word in the selected plane.";
    case 36: return "There are unused, leftover G-code words that aren't used by any command in the block.";
    case 37: return "The G43.1 dynamic tool length offset command cannot apply an offset to an axis other than its configured axis.";
    case 38: return "Tool number greater than max supported value.";
  }
  return nullptr;
}

const char* grbl_alarm_meaning(int code) noexcept {
  switch (code) {
    case 1: return "Hard limit triggered. Machine position is likely lost due to sudden and immediate halt. Re-homing is highly recommended.";
    case 2: return "G-code motion target exceeds machine travel. Machine position safely retained. Alarm may be unlocked.";
    case 3: return "Reset while in motion. Grbl cannot guarantee position. Lost steps are likely. Re-homing is highly recommended.";
    case 4: return "Probe fail. The probe is not in the expected initial state before starting probe cycle.";
    case 5: return "Probe fail. Probe did not contact the workpiece within the programmed travel for G38.2 and G38.4.";
    case 6: return "Homing fail. Reset during active homing cycle.";
    case 7: return "Homing fail. Safety door was opened during active homing cycle.";
    case 8: return "Homing fail. Cycle failed to clear limit switch when pulling off.";
    case 9: return "Homing fail. Could not find limit switch within search distance.";
  }
  return nullptr;
}

}  // namespace lamina::drivers::grbl
