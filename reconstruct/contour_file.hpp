#pragma once
// The contour file (DESIGN.md section 4.2):
//
//   lamina-contours 1
//   # comments and blank lines are allowed anywhere
//   level <z>
//   contour <n>
//   <x> <y>        (n lines; closed implicitly, orientation and order free)
//
// Units mm; levels in any order with strictly distinct z. A '#' starts a
// comment up to the end of its line; CRLF line ends and a UTF-8 byte order
// mark are accepted. The parser reads syntax only: a contour of 1 or 2 points
// is passed on, and the skin rejects it naming the contour's line.
//
// The parser does no I/O and takes bytes as they come (a file, a socket):
//
//   ContourFileParser parser;
//   for (chunk : input) if (parser.parse(chunk).state == bad) ...;
//   if (parser.finish().state == complete) use(parser.take());
//   else report(parser.error());     // "line 12: ..."

#include <cstddef>
#include <filesystem>
#include <map>
#include <stdexcept>
#include <string>
#include <string_view>

#include "reconstruct/contour_set.hpp"

namespace lamina::reconstruct {

/// Where and why a contour file is rejected.
struct ContourFileProblem {
  std::size_t line = 0;  ///< 1-based line of the fault (the last line for a truncated file)
  std::string message;   ///< what is wrong and what was expected
};

/// "line 12: <message>".
std::string to_string(const ContourFileProblem& problem);

class ContourFileParser {
 public:
  enum class State { complete, need_more, bad };
  struct Result {
    State state = State::need_more;
    std::size_t consumed = 0;  ///< bytes of this call taken: all of them unless bad
  };

  /// Lines longer than this are an error, which bounds what the parser buffers.
  static constexpr std::size_t k_max_line_length = 4096;
  /// Larger point counts are an error (a typo, not a contour).
  static constexpr std::size_t k_max_points_per_contour = 100'000'000;

  /// Feeds the next bytes. need_more while the input is fine so far; bad on
  /// the first fault, with consumed up to and including the faulty line. The
  /// parser stays bad: later calls take nothing.
  Result parse(std::string_view bytes);
  /// The input ended: complete, or bad (no header, a contour cut short).
  Result finish();

  State state() const noexcept { return state_; }
  /// The fault, when bad.
  const ContourFileProblem& problem() const noexcept { return problem_; }
  /// The levels read, in file order (complete when finish() said so).
  ContourSet take() { return std::move(result_); }
  /// Lines taken so far.
  std::size_t lines() const noexcept { return line_; }

 private:
  enum class Expect { header, level_or_contour, point };
  bool take_line(std::string_view line);
  bool fail(std::string message);

  State state_ = State::need_more;
  Expect expect_ = Expect::header;
  std::size_t line_ = 0;
  std::string partial_;                 ///< a line not yet ended by '\n'
  std::size_t remaining_points_ = 0;    ///< of the current contour
  std::size_t declared_points_ = 0;
  std::map<double, std::size_t> level_lines_;  ///< z -> its "level" line, for duplicates
  ContourSet result_;
  ContourFileProblem problem_;
};

/// A contour file that cannot be read; what() is "FILE:LINE: message" (or
/// "line LINE: message" when parsed from memory).
class ContourFileError : public std::runtime_error {
 public:
  ContourFileError(std::string what, std::size_t line) : std::runtime_error(std::move(what)), line_(line) {}
  std::size_t line() const noexcept { return line_; }

 private:
  std::size_t line_;
};

/// Parses a whole file held in memory. Throws ContourFileError.
ContourSet parse_contour_file(std::string_view text);

/// Reads and parses a file. Throws ContourFileError naming the file and line.
ContourSet read_contour_file(const std::filesystem::path& path);

/// The file text for `contours`; coordinates print in the shortest form that
/// reads back exactly. Throws std::invalid_argument for what the reader would
/// reject: a non-finite number, an empty contour, two levels with one z.
std::string encode_contour_file(const ContourSet& contours);

/// Writes encode_contour_file(contours). Throws ContourFileError naming the file.
void write_contour_file(const ContourSet& contours, const std::filesystem::path& path);

}  // namespace lamina::reconstruct
