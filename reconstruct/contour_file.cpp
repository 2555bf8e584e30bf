#include "reconstruct/contour_file.hpp"

#include <algorithm>
#include <array>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstring>
#include <fstream>
#include <set>
#include <stdexcept>
#include <system_error>

namespace lamina::reconstruct {
namespace {

constexpr std::string_view k_magic = "lamina-contours";
constexpr std::string_view k_version = "1";
constexpr std::string_view k_byte_order_mark = "\xEF\xBB\xBF";

bool is_blank(char c) { return c == ' ' || c == '\t'; }

/// Splits a line into at most `N` blank-separated words; `extra` gets the
/// first word beyond them, if any.
template <std::size_t N>
std::size_t split(std::string_view line, std::array<std::string_view, N>& words, std::string_view& extra) {
  std::size_t count = 0;
  extra = {};
  std::size_t i = 0;
  while (true) {
    while (i < line.size() && is_blank(line[i])) ++i;
    if (i == line.size()) return count;
    std::size_t j = i;
    while (j < line.size() && !is_blank(line[j])) ++j;
    if (count == N) {
      extra = line.substr(i, j - i);
      return count;
    }
    words[count++] = line.substr(i, j - i);
    i = j;
  }
}

/// Quotes a word for a message, cut short and with control bytes escaped so
/// that garbage cannot garble the one-line message.
std::string quote(std::string_view word) {
  constexpr std::size_t k_max = 40;
  std::string out = "'";
  for (std::size_t i = 0; i < word.size() && i < k_max; ++i) {
    const auto c = static_cast<unsigned char>(word[i]);
    if (c < 0x20 || c == 0x7f || c >= 0x80) {
      constexpr char hex[] = "0123456789abcdef";
      out += "\\x";
      out += hex[c >> 4];
      out += hex[c & 15];
    } else {
      out += static_cast<char>(c);
    }
  }
  if (word.size() > k_max) out += "...";
  return out + "'";
}

enum class NumberStatus { ok, not_a_number, not_finite, out_of_range };

NumberStatus parse_double(std::string_view word, double& value) {
  if (word.size() > 1 && word[0] == '+' && word[1] != '-') word.remove_prefix(1);
  const char* end = word.data() + word.size();
  const auto [ptr, ec] = std::from_chars(word.data(), end, value, std::chars_format::general);
  if (ec == std::errc::result_out_of_range) return ptr == end ? NumberStatus::out_of_range : NumberStatus::not_a_number;
  if (ec != std::errc{} || ptr != end) return NumberStatus::not_a_number;
  return std::isfinite(value) ? NumberStatus::ok : NumberStatus::not_finite;
}

bool parse_count(std::string_view word, std::size_t& value) {
  const char* end = word.data() + word.size();
  const auto [ptr, ec] = std::from_chars(word.data(), end, value);
  return ec == std::errc{} && ptr == end;
}

void append_number(std::string& out, double value) {
  char buffer[32];
  const auto result = std::to_chars(buffer, buffer + sizeof buffer, value);
  out.append(buffer, result.ptr);
}

}  // namespace

std::string to_string(const ContourFileProblem& problem) {
  return "line " + std::to_string(problem.line) + ": " + problem.message;
}

bool ContourFileParser::fail(std::string message) {
  state_ = State::bad;
  problem_ = {line_, std::move(message)};
  return false;
}

ContourFileParser::Result ContourFileParser::parse(std::string_view bytes) {
  if (state_ != State::need_more) return {state_, 0};
  std::size_t start = 0;
  while (start < bytes.size()) {
    const std::size_t newline = bytes.find('\n', start);
    if (newline == std::string_view::npos) {
      if (partial_.size() + (bytes.size() - start) > k_max_line_length) {
        ++line_;
        fail("line longer than " + std::to_string(k_max_line_length) + " characters");
        return {state_, bytes.size()};
      }
      partial_.append(bytes.substr(start));
      return {state_, bytes.size()};
    }
    ++line_;
    std::string_view line = bytes.substr(start, newline - start);
    bool ok;
    if (!partial_.empty()) {
      if (partial_.size() + line.size() > k_max_line_length) {
        fail("line longer than " + std::to_string(k_max_line_length) + " characters");
        return {state_, newline + 1};
      }
      partial_.append(line);
      ok = take_line(partial_);
      partial_.clear();
    } else {
      if (line.size() > k_max_line_length) {
        fail("line longer than " + std::to_string(k_max_line_length) + " characters");
        return {state_, newline + 1};
      }
      ok = take_line(line);
    }
    if (!ok) return {state_, newline + 1};
    start = newline + 1;
  }
  return {state_, bytes.size()};
}

ContourFileParser::Result ContourFileParser::finish() {
  if (state_ != State::need_more) return {state_, 0};
  if (!partial_.empty()) {  // a last line without '\n'
    ++line_;
    const std::string last = std::move(partial_);
    partial_.clear();
    if (!take_line(last)) return {state_, 0};
  }
  if (expect_ == Expect::header) {
    fail("no 'lamina-contours 1' header: the input is empty or holds only comments");
  } else if (expect_ == Expect::point) {
    const RawContour& contour = result_.levels.back().contours.back();
    fail("the input ends inside the contour of line " + std::to_string(contour.source_line) + ": it declares " +
         std::to_string(declared_points_) + " points, " + std::to_string(contour.points.size()) + " given");
  } else {
    state_ = State::complete;
  }
  return {state_, 0};
}

bool ContourFileParser::take_line(std::string_view line) {
  if (line_ == 1 && line.starts_with(k_byte_order_mark)) line.remove_prefix(k_byte_order_mark.size());
  if (const std::size_t hash = line.find('#'); hash != std::string_view::npos) line = line.substr(0, hash);
  if (!line.empty() && line.back() == '\r') line.remove_suffix(1);  // CRLF
  std::array<std::string_view, 2> words;
  std::string_view extra;
  const std::size_t count = split(line, words, extra);
  if (count == 0) return true;  // blank or comment

  switch (expect_) {
    case Expect::header:
      if (words[0] != k_magic)
        return fail("expected the header 'lamina-contours 1', found " + quote(line));
      if (count < 2) return fail("the header needs a version: 'lamina-contours 1'");
      if (words[1] != k_version)
        return fail("unsupported version " + quote(words[1]) + ": this reader reads 'lamina-contours 1'");
      if (!extra.empty()) return fail("unexpected " + quote(extra) + " after the header");
      expect_ = Expect::level_or_contour;
      return true;

    case Expect::point: {
      if (words[0] == "level" || words[0] == "contour") {
        const RawContour& contour = result_.levels.back().contours.back();
        return fail("the contour of line " + std::to_string(contour.source_line) + " declares " +
                    std::to_string(declared_points_) + " points, but only " + std::to_string(contour.points.size()) +
                    " come before this '" + std::string(words[0]) + "'");
      }
      if (count < 2) return fail("expected a point '<x> <y>', found " + quote(line));
      Point2 point;
      for (int axis = 0; axis < 2; ++axis) {
        double& value = axis == 0 ? point.x : point.y;
        const char* name = axis == 0 ? "x" : "y";
        switch (parse_double(words[static_cast<std::size_t>(axis)], value)) {
          case NumberStatus::ok: break;
          case NumberStatus::not_a_number:
            return fail(std::string("bad ") + name + " coordinate " + quote(words[static_cast<std::size_t>(axis)]) +
                        ": expected a number");
          case NumberStatus::not_finite:
            return fail(std::string(name) + " coordinate " + quote(words[static_cast<std::size_t>(axis)]) +
                        " is not a finite number");
          case NumberStatus::out_of_range:
            return fail(std::string(name) + " coordinate " + quote(words[static_cast<std::size_t>(axis)]) +
                        " is out of the range of a double");
        }
      }
      if (!extra.empty()) return fail("unexpected " + quote(extra) + " after the point (a point is '<x> <y>')");
      result_.levels.back().contours.back().points.push_back(point);
      if (--remaining_points_ == 0) expect_ = Expect::level_or_contour;
      return true;
    }

    case Expect::level_or_contour:
      if (words[0] == "level") {
        if (count < 2) return fail("'level' needs its height: 'level <z>'");
        if (!extra.empty()) return fail("unexpected " + quote(extra) + " after 'level <z>'");
        double z = 0;
        switch (parse_double(words[1], z)) {
          case NumberStatus::ok: break;
          case NumberStatus::not_a_number: return fail("bad level height " + quote(words[1]) + ": expected a number");
          case NumberStatus::not_finite: return fail("level height " + quote(words[1]) + " is not a finite number");
          case NumberStatus::out_of_range:
            return fail("level height " + quote(words[1]) + " is out of the range of a double");
        }
        const auto [it, inserted] = level_lines_.emplace(z, line_);
        if (!inserted)
          return fail("level z = " + std::string(words[1]) + " repeats the level of line " +
                      std::to_string(it->second) + ": levels need distinct heights");
        result_.levels.push_back(RawLevel{z, {}, line_});
        return true;
      }
      if (words[0] == "contour") {
        if (result_.levels.empty()) return fail("'contour' before any 'level <z>' line");
        if (count < 2) return fail("'contour' needs its point count: 'contour <n>'");
        if (!extra.empty()) return fail("unexpected " + quote(extra) + " after 'contour <n>'");
        std::size_t n = 0;
        if (!parse_count(words[1], n)) return fail("bad point count " + quote(words[1]) + ": expected a whole number");
        if (n == 0) return fail("a contour needs points: 'contour 0'");
        if (n > k_max_points_per_contour)
          return fail("point count " + std::string(words[1]) + " is more than the " +
                      std::to_string(k_max_points_per_contour) + " a contour may have");
        RawContour contour;
        contour.source_line = line_;
        contour.points.reserve(std::min<std::size_t>(n, 4096));  // the count is a claim until the points come
        result_.levels.back().contours.push_back(std::move(contour));
        remaining_points_ = declared_points_ = n;
        expect_ = Expect::point;
        return true;
      }
      if (words[0] == k_magic) return fail("a second header: the file has one, at its start");
      {
        double ignored;
        if (parse_double(words[0], ignored) != NumberStatus::not_a_number) {
          if (result_.levels.empty() || result_.levels.back().contours.empty())
            return fail("a point outside any contour: points follow a 'contour <n>' line");
          const RawContour& last = result_.levels.back().contours.back();
          return fail("a point outside any contour: the contour of line " + std::to_string(last.source_line) +
                      " has its " + std::to_string(last.points.size()) + " points already");
        }
      }
      return fail("expected 'level <z>' or 'contour <n>', found " + quote(line));
  }
  return fail("internal parser state");
}

ContourSet parse_contour_file(std::string_view text) {
  ContourFileParser parser;
  if (parser.parse(text).state != ContourFileParser::State::bad) parser.finish();
  if (parser.state() != ContourFileParser::State::complete)
    throw ContourFileError(to_string(parser.problem()), parser.problem().line);
  return parser.take();
}

ContourSet read_contour_file(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw ContourFileError(path.string() + ": cannot open: " + std::strerror(errno), 0);
  ContourFileParser parser;
  std::array<char, 1 << 16> buffer;
  while (parser.state() == ContourFileParser::State::need_more) {
    in.read(buffer.data(), buffer.size());
    const auto got = static_cast<std::size_t>(in.gcount());
    if (got > 0) parser.parse(std::string_view(buffer.data(), got));
    if (in.bad()) throw ContourFileError(path.string() + ": read error: " + std::strerror(errno), parser.lines());
    if (got < buffer.size() && in.eof()) {
      parser.finish();
      break;
    }
  }
  if (parser.state() != ContourFileParser::State::complete)
    throw ContourFileError(path.string() + ":" + std::to_string(parser.problem().line) + ": " +
                               parser.problem().message,
                           parser.problem().line);
  return parser.take();
}

std::string encode_contour_file(const ContourSet& contours) {
  std::string out = "lamina-contours 1\n";
  std::set<double> heights;
  for (std::size_t l = 0; l < contours.levels.size(); ++l) {
    const RawLevel& level = contours.levels[l];
    if (!std::isfinite(level.z))
      throw std::invalid_argument("contour file: level " + std::to_string(l) + " has a non-finite z");
    if (!heights.insert(level.z).second) {
      std::string z;
      append_number(z, level.z);
      throw std::invalid_argument("contour file: two levels at z = " + z);
    }
    out += "level ";
    append_number(out, level.z);
    out += '\n';
    for (std::size_t c = 0; c < level.contours.size(); ++c) {
      const auto& points = level.contours[c].points;
      if (points.empty())
        throw std::invalid_argument("contour file: contour " + std::to_string(c) + " of level " + std::to_string(l) +
                                    " has no points");
      out += "contour ";
      out += std::to_string(points.size());
      out += '\n';
      for (const Point2& p : points) {
        if (!std::isfinite(p.x) || !std::isfinite(p.y))
          throw std::invalid_argument("contour file: contour " + std::to_string(c) + " of level " +
                                      std::to_string(l) + " has a non-finite point");
        append_number(out, p.x);
        out += ' ';
        append_number(out, p.y);
        out += '\n';
      }
    }
  }
  return out;
}

void write_contour_file(const ContourSet& contours, const std::filesystem::path& path) {
  std::string text;
  try {
    text = encode_contour_file(contours);
  } catch (const std::invalid_argument& e) {
    throw ContourFileError(path.string() + ": " + e.what(), 0);
  }
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  if (!out) throw ContourFileError(path.string() + ": cannot open for writing: " + std::strerror(errno), 0);
  out.write(text.data(), static_cast<std::streamsize>(text.size()));
  out.close();
  if (!out) throw ContourFileError(path.string() + ": write failed: " + std::strerror(errno), 0);
}

}  // namespace lamina::reconstruct
