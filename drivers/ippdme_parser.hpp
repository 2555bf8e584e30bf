#pragma once
// I++ DME (DESIGN.md section 4.8, IPPDME.md) on the wire, parsed without I/O
// and incrementally (CONVENTIONS.md: the shape of Asio's request_parser).
//
// A server line is a tag, a space, one marker and data:
//
//   00012 &                                   ack: the command was received
//   00012 # X(150.0012), Y(124.0003), Z(30)   data (zero or more lines)
//   00012 %                                   done (last)
//   00012 ! Error(2, 1006, "PtMeas", "Surface not found")
//   E0000 ! Error(3, 0008, StartSession, Protocol error)   the server's own
//   E0001 %                                   an event command's (AbortE)
//
// Tolerated, because servers the project did not write do it: CR LF, LF or
// a lone CR as the line end; more than one space between the parts; error
// strings quoted or not (an unquoted text may hold commas); the items of a
// data line in any order (read by name). Refused (`bad`, the line consumed
// so the caller can resynchronise): a tag that is not five digits or E and
// four digits, an unknown marker, characters outside ASCII 32-126, a line
// longer than k_max_line_length.
//
// The same element grammar (numbers, "strings", words, Name(args...)) reads
// the client's command lines in the emulator (parse_command).

#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "drivers/device.hpp"

namespace lamina::drivers::ippdme {

/// Longest line the specification allows (65,536 characters, the line end aside).
constexpr std::size_t k_max_line_length = 65536;
/// Deepest Name(Name(...)) nesting accepted (the specification needs 3).
constexpr int k_max_nesting = 16;

/// A transaction tag: 00001-99999 for ordinary commands, E0001-E9999 for
/// event commands (the fast queue), E0000 for the server's own events.
struct Tag {
  bool event = false;
  std::uint32_t number = 0;
  std::string text() const;  ///< "00012", "E0000"
  friend bool operator==(const Tag&, const Tag&) = default;
};

enum class Marker { ack, data, done, error };
const char* to_string(Marker m) noexcept;

/// `Error(severity, code, method, text)`.
struct ErrorReport {
  int severity = 0;   ///< 0 information, 1 warning, 2 repairable, 3 needs the user, 9 fatal
  int code = 0;       ///< 0000-9999
  std::string method; ///< the command that raised it (may be empty)
  std::string text;
};

struct Response {
  Tag tag;
  Marker marker = Marker::ack;
  std::string data;   ///< '#': the data after the marker, trimmed
  ErrorReport error;  ///< '!'
};

enum class ParseStatus { complete, need_more, bad };

struct ParseResult {
  ParseStatus status = ParseStatus::need_more;
  std::size_t consumed = 0;  ///< bytes of [begin, end) used, line end included
};

class ResponseParser {
public:
  /// Consume bytes up to the end of one non-blank line (or all of them).
  /// complete: `out` holds the response; bad: the line was garbage
  /// (`bad_line()` says what it was); need_more: all consumed into a partial line.
  ParseResult parse(const char* begin, const char* end, Response& out);
  /// The last line that parsed as bad, truncated to 80 characters, for messages.
  const std::string& bad_line() const noexcept { return bad_line_; }
  /// Why it was bad ("unknown marker 'x'").
  const std::string& bad_reason() const noexcept { return bad_reason_; }
  void reset() noexcept;

private:
  std::string line_;
  bool overlong_ = false;
  bool after_cr_ = false;  ///< the last byte ended a line with CR: a LF next belongs to it
  std::string bad_line_, bad_reason_;
};

/// One complete line (no line end); nullopt (and `why`) when it is not a server line.
std::optional<Response> parse_response_line(std::string_view line, std::string* why = nullptr);

/// An element of an argument list: a number, a "string", a bare word
/// (Tool.PtMeasPar.Approach) or a call Name(args...).
struct Element {
  enum class Kind { number, string, word, call };
  Kind kind = Kind::number;
  double number = 0;
  std::string text;            ///< the string's contents, the word, or the call's name
  std::vector<Element> args;   ///< a call's arguments
};

/// Comma-separated elements ("X(1), Y(2)", "1.5,2,3", "\"1.4.3\""); an empty
/// text is an empty list. nullopt (and `why`) when it does not parse.
std::optional<std::vector<Element>> parse_elements(std::string_view text, std::string* why = nullptr);

/// The call named `name` among `items`, or nullptr.
const Element* find_call(const std::vector<Element>& items, std::string_view name) noexcept;
/// The numbers of a call's arguments, when all of them are numbers.
std::optional<std::vector<double>> numbers_of(const Element& call);

/// A point as OnPtMeasReport(X(),Y(),Z(),IJK(),ER()) reports it: fields read
/// by name, in any order; X, Y and Z are required, the others optional.
struct PointData {
  Vec3 centre;                 ///< the tool's ball centre, mm
  std::optional<Vec3> normal;  ///< IJK: the measured surface direction (unit when given)
  std::optional<double> radius;  ///< ER: the effective ball radius, mm
};
std::optional<PointData> parse_point(std::string_view data, std::string* why = nullptr);

/// A scan data line: bare numbers, a whole number of points of `fields`
/// numbers each (OnScanReport(X(),Y(),Z(),IJK()) has 6).
std::optional<std::vector<double>> parse_scan_numbers(std::string_view data, std::size_t fields,
                                                      std::string* why = nullptr);

/// `DMEVersion("1.4.3")` (or unquoted) -> "1.4.3".
std::optional<std::string> parse_dme_version(std::string_view data);

/// A client command line: "00012 PtMeas(X(1),Y(2),Z(3),IJK(0,0,1))".
struct CommandLine {
  Tag tag;
  std::string name;            ///< "PtMeas"
  std::vector<Element> args;
};
std::optional<CommandLine> parse_command(std::string_view line, std::string* why = nullptr);

/// A number as I++ DME writes it: at most 16 significant digits, no
/// trailing zeros ("150.0012", "-1", "1e-05").
std::string format_number(double value);

/// The meaning of an I++ DME error number (IPPDME.md's table), or nullptr.
const char* error_meaning(int code) noexcept;
/// Its default severity, or -1 when the number is not in the table.
int default_severity(int code) noexcept;

}  // namespace lamina::drivers::ippdme
