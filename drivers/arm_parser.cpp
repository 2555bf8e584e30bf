#include "drivers/arm_parser.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>

namespace lamina::drivers::arm {

namespace {

bool is_space(char c) { return c == ' ' || c == '\t'; }

std::string_view next_field(std::string_view& s) {
  while (!s.empty() && is_space(s.front())) s.remove_prefix(1);
  std::size_t n = 0;
  while (n < s.size() && !is_space(s[n])) ++n;
  const auto field = s.substr(0, n);
  s.remove_prefix(n);
  return field;
}

bool to_double(std::string_view s, double& out) {
  if (!s.empty() && s.front() == '+') s.remove_prefix(1);
  if (s.empty()) return false;
  const auto [ptr, ec] = std::from_chars(s.data(), s.data() + s.size(), out);
  return ec == std::errc() && ptr == s.data() + s.size() && std::isfinite(out);
}

}  // namespace

bool parse_line(std::string_view line, Line& out) {
  if (line.empty()) return false;
  if (line.front() == '#') {
    line.remove_prefix(1);
    while (!line.empty() && is_space(line.front())) line.remove_prefix(1);
    out.kind = LineKind::message;
    out.text = std::string(line);
    out.sample = {};
    return true;
  }
  if (next_field(line) != "P") return false;
  double values[4];
  for (double& v : values)
    if (!to_double(next_field(line), v)) return false;
  const auto buttons = next_field(line);
  std::uint32_t mask = 0;
  if (buttons.empty()) return false;
  const auto [ptr, ec] = std::from_chars(buttons.data(), buttons.data() + buttons.size(), mask);
  if (ec != std::errc() || ptr != buttons.data() + buttons.size()) return false;
  if (!next_field(line).empty()) return false;  // trailing garbage
  if (values[0] < 0) return false;              // timestamps count up from the arm's start
  out.kind = LineKind::sample;
  out.sample = ArmSample{values[0], Vec3{values[1], values[2], values[3]}, mask};
  out.text.clear();
  return true;
}

void StreamParser::reset() noexcept {
  line_.clear();
  overlong_ = false;
}

ParseResult StreamParser::parse(const char* begin, const char* end, Line& out) {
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
    while (!line.empty() && (line.back() == '\r' || is_space(line.back()))) line.remove_suffix(1);
    if (line.size() > k_max_line_length) overlong_ = true;
    const auto consumed = static_cast<std::size_t>(p - begin);
    if (line.empty() && !overlong_) {
      reset();
      continue;
    }
    const bool ok = !overlong_ && parse_line(line, out);
    if (!ok) bad_line_ = std::string(line.substr(0, 80));
    reset();
    return {ok ? ParseStatus::complete : ParseStatus::bad, consumed};
  }
  return {ParseStatus::need_more, static_cast<std::size_t>(end - begin)};
}

}  // namespace lamina::drivers::arm
