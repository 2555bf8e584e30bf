#pragma once
// GRBL 1.1 replies, parsed incrementally without I/O (CONVENTIONS.md: the
// shape of Asio's request_parser). Feed it whatever the serial port gave; it
// keeps a partial line between calls and yields one typed message per line:
//
//   ok                         -> ok
//   error:N                    -> error   (code N, meaning from grbl_error_meaning)
//   ALARM:N                    -> alarm   (code N, meaning from grbl_alarm_meaning)
//   <Idle|MPos:x,y,z|FS:f,s>   -> status  (state, sub-state, machine position, feed)
//   [PRB:x,y,z:1]              -> probe   (position, success flag)
//   [MSG:text]                 -> feedback (text)
//   [GC:...] [VER:...] ...     -> info    (tag and text)
//   Grbl 1.1h ['$' for help]   -> banner  (version)
//   $N=V                       -> setting (id and value)
//
// Blank lines are skipped. Anything else, or a line longer than
// k_max_line_length, is `bad` (the bytes are consumed so the caller can
// resynchronise on the next line).

#include <cstddef>
#include <optional>
#include <string>
#include <string_view>

#include "drivers/device.hpp"

namespace lamina::drivers::grbl {

/// GRBL's serial receive buffer (RX_BUFFER_SIZE): what character counting counts against.
constexpr std::size_t k_rx_buffer_size = 128;
/// GRBL's line buffer (LINE_BUFFER_SIZE): longer lines get error:11.
constexpr std::size_t k_max_command_length = 80;
/// Longest reply line the parser accepts before calling it garbage.
constexpr std::size_t k_max_line_length = 256;

enum class MachineState { idle, run, hold, jog, alarm, door, check, home, sleep };
const char* to_string(MachineState s) noexcept;
/// "Idle", "Run", "Hold", ... as GRBL spells them; nullopt for anything else.
std::optional<MachineState> machine_state_from(std::string_view word) noexcept;

struct StatusReport {
  MachineState state = MachineState::idle;
  int substate = -1;          ///< Hold:0 / Hold:1, Door:N; -1 when absent
  Vec3 machine_position;      ///< MPos (or WPos + WCO when only those were given), mm
  bool has_machine_position = false;
  double feed_mm_per_min = 0;
  double spindle_rpm = 0;
  int planner_blocks_free = -1;  ///< Bf:blocks,bytes; -1 when absent
  int rx_bytes_free = -1;
  bool probe_pin = false;     ///< Pn: contains P
};

enum class MessageKind { ok, error, alarm, status, probe, feedback, info, banner, setting };

struct Message {
  MessageKind kind = MessageKind::ok;
  int code = 0;               ///< error:N / ALARM:N / $N=
  double value = 0;           ///< $N=V
  StatusReport status;        ///< kind == status
  Vec3 probe_position;        ///< kind == probe
  bool probe_success = false; ///< kind == probe
  std::string tag;            ///< info: "GC", "VER", ... ; banner: "Grbl"
  std::string text;           ///< feedback / info text, banner version ("1.1h")
};

enum class ParseStatus { complete, need_more, bad };

struct ParseResult {
  ParseStatus status = ParseStatus::need_more;
  std::size_t consumed = 0;   ///< bytes of [begin, end) used, including the line end
};

class ReplyParser {
public:
  /// Consume bytes up to the end of one non-blank line (or all of them).
  /// complete: `out` holds the message; bad: the line was garbage (`bad_line()`
  /// says what it was); need_more: everything was consumed into a partial line.
  ParseResult parse(const char* begin, const char* end, Message& out);
  /// The last line that parsed as bad (for error messages), truncated.
  const std::string& bad_line() const noexcept { return bad_line_; }
  void reset() noexcept;

private:
  std::string line_;
  bool overlong_ = false;
  std::string bad_line_;
};

/// Parse one complete line (no line end); nullopt when it is not a GRBL reply.
std::optional<Message> parse_line(std::string_view line);

/// GRBL 1.1's meaning of error:N and ALARM:N (its doc/csv tables), or nullptr.
const char* grbl_error_meaning(int code) noexcept;
const char* grbl_alarm_meaning(int code) noexcept;

}  // namespace lamina::drivers::grbl
