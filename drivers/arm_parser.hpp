#pragma once
// The arm's sample stream (DESIGN.md section 4.6), parsed incrementally
// without I/O, in the same parse(begin, end) shape as the GRBL parser:
//
//   P <t_ms> <x> <y> <z> <buttons>    a sample (mm; buttons: bit 0 take point, bit 1 end of level)
//   # <text>                          a device message
//
// Fields are separated by one or more spaces or tabs; a trailing CR is
// ignored; blank lines are skipped. Anything else is `bad`.

#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

#include "drivers/device.hpp"

namespace lamina::drivers::arm {

constexpr std::uint32_t k_button_take_point = 1u << 0;
constexpr std::uint32_t k_button_end_of_level = 1u << 1;
constexpr std::size_t k_max_line_length = 256;

enum class LineKind { sample, message };

struct Line {
  LineKind kind = LineKind::sample;
  ArmSample sample;   ///< kind == sample
  std::string text;   ///< kind == message, without the leading '#' and space
};

enum class ParseStatus { complete, need_more, bad };

struct ParseResult {
  ParseStatus status = ParseStatus::need_more;
  std::size_t consumed = 0;
};

class StreamParser {
public:
  ParseResult parse(const char* begin, const char* end, Line& out);
  const std::string& bad_line() const noexcept { return bad_line_; }
  void reset() noexcept;

private:
  std::string line_;
  bool overlong_ = false;
  std::string bad_line_;
};

/// One complete line without its line end; false when it is not a valid line.
bool parse_line(std::string_view line, Line& out);

}  // namespace lamina::drivers::arm
