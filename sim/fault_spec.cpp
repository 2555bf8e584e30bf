#include "sim/fault_spec.hpp"

#include <charconv>
#include <cmath>
#include <functional>
#include <map>

namespace lamina::sim {

const char* const k_fault_spec_help =
    "fault SPEC (comma list, seeded by --seed):\n"
    "  drop=P                 drop each byte the machine sends with probability P\n"
    "                         (GRBL and arm lines, Modbus reply frames: a short frame, a timeout)\n"
    "  corrupt=P              flip one bit of each byte sent with probability P (Modbus RTU: a CRC\n"
    "                         error; Modbus TCP: only the MBAP header and function code, as TCP's\n"
    "                         own checksum guards the payload)\n"
    "  delay=MS               hold every reply back by MS milliseconds\n"
    "  disconnect-after=S     drop the link after S seconds\n"
    "  disconnect-commands=N  drop the link after N commands\n"
    "  reconnect-after=S      bring the link back S seconds after a disconnect\n"
    "  miss=P                 a real touch is not reported with probability P\n"
    "  false-touch=P          a probe move triggers in free air with probability P\n"
    "  alarm-at=N             raise an alarm when command N arrives\n"
    "  modbus-exception=N     answer every Nth Modbus request with exception 4\n"
    "  silence-after=N        stop answering after N requests\n";

bool FaultSpec::any() const noexcept {
  return drop_probability > 0 || corrupt_probability > 0 || delay_ms > 0 || disconnect_after_s ||
         disconnect_after_commands || miss_probability > 0 || false_touch_probability > 0 || alarm_at_command ||
         modbus_exception_every || silence_after_requests;
}

namespace {

std::string quoted(std::string_view s) { return "'" + std::string(s) + "'"; }

double number(std::string_view item, std::string_view text) {
  double value = 0;
  const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), value);
  if (text.empty() || ec != std::errc{} || end != text.data() + text.size() || !std::isfinite(value))
    throw FaultSpecError("--fault item " + quoted(item) + ": " + quoted(text) + " is not a number");
  return value;
}

double probability(std::string_view item, std::string_view text) {
  const double p = number(item, text);
  if (p < 0 || p > 1) throw FaultSpecError("--fault item " + quoted(item) + ": probability must be in [0, 1]");
  return p;
}

double positive(std::string_view item, std::string_view text) {
  const double v = number(item, text);
  if (v <= 0) throw FaultSpecError("--fault item " + quoted(item) + ": must be positive");
  return v;
}

/// The emulators turn the delay into whole microseconds (a long long): a
/// bound keeps delay=1e308 from overflowing that cast.
double delay(std::string_view item, std::string_view text) {
  constexpr double k_max_delay_ms = 3'600'000;  // an hour
  const double v = positive(item, text);
  if (v > k_max_delay_ms) throw FaultSpecError("--fault item " + quoted(item) + ": at most 3600000 ms (an hour)");
  return v;
}

std::uint64_t count(std::string_view item, std::string_view text) {
  std::uint64_t value = 0;
  const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), value);
  if (text.empty() || ec != std::errc{} || end != text.data() + text.size() || value == 0)
    throw FaultSpecError("--fault item " + quoted(item) + ": " + quoted(text) + " is not a positive integer");
  return value;
}

}  // namespace

FaultSpec parse_fault_spec(std::string_view spec) {
  using Setter = std::function<void(FaultSpec&, std::string_view item, std::string_view value)>;
  static const std::map<std::string_view, Setter> k_items{
      {"drop", [](FaultSpec& f, auto i, auto v) { f.drop_probability = probability(i, v); }},
      {"corrupt", [](FaultSpec& f, auto i, auto v) { f.corrupt_probability = probability(i, v); }},
      {"delay", [](FaultSpec& f, auto i, auto v) { f.delay_ms = delay(i, v); }},
      {"disconnect-after", [](FaultSpec& f, auto i, auto v) { f.disconnect_after_s = positive(i, v); }},
      {"disconnect-commands", [](FaultSpec& f, auto i, auto v) { f.disconnect_after_commands = count(i, v); }},
      {"reconnect-after", [](FaultSpec& f, auto i, auto v) { f.reconnect_after_s = positive(i, v); }},
      {"miss", [](FaultSpec& f, auto i, auto v) { f.miss_probability = probability(i, v); }},
      {"false-touch", [](FaultSpec& f, auto i, auto v) { f.false_touch_probability = probability(i, v); }},
      {"alarm-at", [](FaultSpec& f, auto i, auto v) { f.alarm_at_command = count(i, v); }},
      {"modbus-exception", [](FaultSpec& f, auto i, auto v) { f.modbus_exception_every = count(i, v); }},
      {"silence-after", [](FaultSpec& f, auto i, auto v) { f.silence_after_requests = count(i, v); }},
  };
  FaultSpec faults;
  std::string_view rest = spec;
  while (!rest.empty()) {
    const auto comma = rest.find(',');
    const std::string_view item = rest.substr(0, comma);
    rest = comma == std::string_view::npos ? std::string_view{} : rest.substr(comma + 1);
    if (item.empty()) throw FaultSpecError("--fault: empty item in " + quoted(spec));
    const auto equals = item.find('=');
    if (equals == std::string_view::npos)
      throw FaultSpecError("--fault item " + quoted(item) + ": expected NAME=VALUE");
    const auto found = k_items.find(item.substr(0, equals));
    if (found == k_items.end())
      throw FaultSpecError("--fault item " + quoted(item) + ": unknown fault (see lamina-sim --help)");
    found->second(faults, item, item.substr(equals + 1));
  }
  return faults;
}

ByteFaults::ByteFaults(const FaultSpec& faults, std::uint64_t seed)
    : drop_(faults.drop_probability), corrupt_(faults.corrupt_probability), rng_(seed) {}

std::size_t ByteFaults::apply(std::string& bytes, std::size_t corruptible) {
  if (!active()) return 0;
  std::uniform_real_distribution<double> u(0, 1);
  std::size_t kept = 0, damaged = 0;
  for (std::size_t i = 0; i < bytes.size(); ++i) {
    char c = bytes[i];
    if (drop_ > 0 && u(rng_) < drop_) {
      ++dropped_;
      ++damaged;
      continue;
    }
    if (i < corruptible && corrupt_ > 0 && u(rng_) < corrupt_) {
      c = static_cast<char>(c ^ (1 << (rng_() % 8)));
      ++corrupted_;
      ++damaged;
    }
    bytes[kept++] = c;
  }
  bytes.resize(kept);
  return damaged;
}

}  // namespace lamina::sim
