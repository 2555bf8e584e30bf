#include "drivers/ippdme_parser.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>

namespace lamina::drivers::ippdme {

namespace {

bool is_space(char c) noexcept { return c == ' ' || c == '\t'; }

std::string_view trim(std::string_view s) noexcept {
  while (!s.empty() && is_space(s.front())) s.remove_prefix(1);
  while (!s.empty() && is_space(s.back())) s.remove_suffix(1);
  return s;
}

bool is_digit(char c) noexcept { return c >= '0' && c <= '9'; }
bool is_ident_start(char c) noexcept { return (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || c == '_'; }
bool is_ident(char c) noexcept { return is_ident_start(c) || is_digit(c) || c == '.'; }

void say(std::string* why, std::string text) {
  if (why) *why = std::move(text);
}

bool parse_double(std::string_view s, double& out) {
  if (s.empty() || s.size() > 64) return false;
  if (s.front() == '+') {
    s.remove_prefix(1);
    if (s.empty() || s.front() == '+' || s.front() == '-') return false;
  }
  const auto [ptr, ec] = std::from_chars(s.data(), s.data() + s.size(), out);
  return ec == std::errc() && ptr == s.data() + s.size() && std::isfinite(out);
}

bool parse_int(std::string_view s, int& out) {
  s = trim(s);
  if (s.empty() || s.size() > 9) return false;
  if (s.front() == '+') s.remove_prefix(1);
  const auto [ptr, ec] = std::from_chars(s.data(), s.data() + s.size(), out);
  return ec == std::errc() && ptr == s.data() + s.size();
}

/// Recursive descent over the element grammar (see the header).
class ElementReader {
public:
  explicit ElementReader(std::string_view text) : s_(text) {}

  bool list(std::vector<Element>& out, int depth, char close) {
    skip();
    if (at_end() || peek() == close) return true;  // empty list
    for (;;) {
      Element e;
      if (!element(e, depth)) return false;
      out.push_back(std::move(e));
      skip();
      if (at_end() || peek() == close) return true;
      if (peek() != ',') return fail("expected ',' or the end at column " + column());
      ++i_;
    }
  }

  bool done() {
    skip();
    return at_end();
  }
  const std::string& why() const noexcept { return why_; }
  std::string column() const { return std::to_string(i_ + 1); }

private:
  bool element(Element& e, int depth) {
    skip();
    if (at_end()) return fail("an element is missing at the end");
    const char c = peek();
    if (c == '"') {
      const auto close = s_.find('"', i_ + 1);
      if (close == std::string_view::npos) return fail("a string opened at column " + column() + " is not closed");
      e.kind = Element::Kind::string;
      e.text = std::string(s_.substr(i_ + 1, close - i_ - 1));
      i_ = close + 1;
      return true;
    }
    if (is_digit(c) || c == '-' || c == '+' || c == '.') {
      const std::size_t start = i_;
      while (!at_end() && (is_digit(peek()) || peek() == '.' || peek() == '-' || peek() == '+' || peek() == 'e' ||
                           peek() == 'E'))
        ++i_;
      const auto token = s_.substr(start, i_ - start);
      if (!parse_double(token, e.number)) return fail("'" + std::string(token.substr(0, 40)) + "' is not a number");
      e.kind = Element::Kind::number;
      return true;
    }
    if (!is_ident_start(c)) return fail(std::string("unexpected character '") + c + "' at column " + column());
    const std::size_t start = i_;
    while (!at_end() && is_ident(peek())) ++i_;
    e.text = std::string(s_.substr(start, i_ - start));
    skip();
    if (at_end() || peek() != '(') {
      e.kind = Element::Kind::word;
      return true;
    }
    if (depth >= k_max_nesting) return fail("nested deeper than " + std::to_string(k_max_nesting));
    ++i_;  // '('
    e.kind = Element::Kind::call;
    if (!list(e.args, depth + 1, ')')) return false;
    if (at_end() || peek() != ')') return fail("'" + e.text + "(' is not closed");
    ++i_;
    return true;
  }

  void skip() {
    while (!at_end() && is_space(peek())) ++i_;
  }
  bool at_end() const noexcept { return i_ >= s_.size(); }
  char peek() const noexcept { return s_[i_]; }
  bool fail(std::string why) {
    why_ = std::move(why);
    return false;
  }

  std::string_view s_;
  std::size_t i_ = 0;
  std::string why_;
};

std::optional<Tag> parse_tag(std::string_view s) {
  if (s.size() != 5) return std::nullopt;
  Tag tag;
  std::size_t first = 0;
  if (s[0] == 'E') {
    tag.event = true;
    first = 1;
  }
  std::uint32_t n = 0;
  for (std::size_t i = first; i < 5; ++i) {
    if (!is_digit(s[i])) return std::nullopt;
    n = n * 10 + static_cast<std::uint32_t>(s[i] - '0');
  }
  if (!tag.event && n == 0) return std::nullopt;  // 00000 is no tag
  tag.number = n;
  return tag;
}

/// Splits an Error(...) body at its top-level commas (outside quotes and parentheses).
std::vector<std::string_view> split_fields(std::string_view body) {
  std::vector<std::string_view> fields;
  bool quoted = false;
  int depth = 0;
  std::size_t start = 0;
  for (std::size_t i = 0; i < body.size(); ++i) {
    const char c = body[i];
    if (c == '"') quoted = !quoted;
    else if (!quoted && c == '(') ++depth;
    else if (!quoted && c == ')') --depth;
    else if (!quoted && depth == 0 && c == ',') {
      fields.push_back(body.substr(start, i - start));
      start = i + 1;
    }
  }
  fields.push_back(body.substr(start));
  return fields;
}

std::string unquote(std::string_view s) {
  s = trim(s);
  if (s.size() >= 2 && s.front() == '"' && s.back() == '"') s = s.substr(1, s.size() - 2);
  return std::string(s);
}

std::optional<ErrorReport> parse_error(std::string_view data, std::string* why) {
  data = trim(data);
  if (!data.starts_with("Error")) {
    say(why, "an error line without Error(...)");
    return std::nullopt;
  }
  data = trim(data.substr(5));
  if (data.size() < 2 || data.front() != '(' || data.back() != ')') {
    say(why, "Error(...) is not closed");
    return std::nullopt;
  }
  const auto body = data.substr(1, data.size() - 2);
  const auto fields = split_fields(body);
  if (fields.size() < 2) {
    say(why, "Error(...) needs a severity and a number");
    return std::nullopt;
  }
  ErrorReport e;
  if (!parse_int(fields[0], e.severity) || e.severity < 0 || e.severity > 9) {
    say(why, "bad error severity '" + std::string(trim(fields[0]).substr(0, 20)) + "'");
    return std::nullopt;
  }
  if (!parse_int(fields[1], e.code) || e.code < 0 || e.code > 9999) {
    say(why, "bad error number '" + std::string(trim(fields[1]).substr(0, 20)) + "'");
    return std::nullopt;
  }
  if (fields.size() >= 3) e.method = unquote(fields[2]);
  if (fields.size() >= 4) {
    // An unquoted text may hold commas: everything after the third comma.
    const auto text_start = static_cast<std::size_t>(fields[3].data() - body.data());
    e.text = unquote(body.substr(text_start));
  }
  return e;
}

}  // namespace

std::string Tag::text() const {
  char b[8];
  if (event) std::snprintf(b, sizeof b, "E%04u", static_cast<unsigned>(number % 10000));
  else std::snprintf(b, sizeof b, "%05u", static_cast<unsigned>(number % 100000));
  return b;
}

const char* to_string(Marker m) noexcept {
  switch (m) {
    case Marker::ack: return "&";
    case Marker::data: return "#";
    case Marker::done: return "%";
    case Marker::error: return "!";
  }
  return "?";
}

std::optional<Response> parse_response_line(std::string_view line, std::string* why) {
  for (char c : line) {
    const auto u = static_cast<unsigned char>(c);
    if ((u < 32 && c != '\t') || u > 126) {
      char b[48];
      std::snprintf(b, sizeof b, "a byte 0x%02x outside ASCII 32-126", u);
      say(why, b);
      return std::nullopt;
    }
  }
  line = trim(line);
  const auto space = line.find_first_of(" \t");
  const auto tag = parse_tag(line.substr(0, space));
  if (!tag) {
    say(why, "'" + std::string(line.substr(0, std::min<std::size_t>(space, 12))) +
                 "' is not a tag (five digits, or E and four digits)");
    return std::nullopt;
  }
  if (space == std::string_view::npos) {
    say(why, "a tag without a marker");
    return std::nullopt;
  }
  auto rest = trim(line.substr(space));
  Response r;
  r.tag = *tag;
  const char marker = rest.empty() ? '\0' : rest.front();
  rest = trim(rest.substr(rest.empty() ? 0 : 1));
  switch (marker) {
    case '&':
    case '%':
      if (!rest.empty()) {
        say(why, std::string("data after the '") + marker + "' marker");
        return std::nullopt;
      }
      r.marker = marker == '&' ? Marker::ack : Marker::done;
      return r;
    case '#':
      r.marker = Marker::data;
      r.data = std::string(rest);
      return r;
    case '!': {
      auto e = parse_error(rest, why);
      if (!e) return std::nullopt;
      r.marker = Marker::error;
      r.error = std::move(*e);
      return r;
    }
    default:
      say(why, marker ? std::string("unknown marker '") + marker + "'" : std::string("no marker after the tag"));
      return std::nullopt;
  }
}

void ResponseParser::reset() noexcept {
  line_.clear();
  overlong_ = false;
  after_cr_ = false;
}

ParseResult ResponseParser::parse(const char* begin, const char* end, Response& out) {
  const char* p = begin;
  while (p != end) {
    if (after_cr_) {  // CR LF: the LF ends nothing new
      after_cr_ = false;
      if (*p == '\n') {
        ++p;
        continue;
      }
    }
    const char* stop = p;
    while (stop != end && *stop != '\n' && *stop != '\r') ++stop;
    const std::size_t room = k_max_line_length + 1 - std::min(line_.size(), k_max_line_length + 1);
    const std::size_t take = std::min<std::size_t>(static_cast<std::size_t>(stop - p), room);
    line_.append(p, take);
    if (static_cast<std::size_t>(stop - p) > take) overlong_ = true;
    if (stop == end) return {ParseStatus::need_more, static_cast<std::size_t>(end - begin)};
    after_cr_ = *stop == '\r';
    p = stop + 1;
    const bool cr = after_cr_;
    std::string_view line = trim(line_);
    if (line_.size() > k_max_line_length) overlong_ = true;
    if (line.empty() && !overlong_) {
      line_.clear();
      continue;
    }
    std::string why;
    auto response = overlong_ ? std::nullopt : parse_response_line(line, &why);
    const auto consumed = static_cast<std::size_t>(p - begin);
    if (!response) {
      bad_line_ = std::string(line.substr(0, 80));
      bad_reason_ = overlong_ ? "a line longer than " + std::to_string(k_max_line_length) + " characters" : why;
      reset();
      after_cr_ = cr;
      return {ParseStatus::bad, consumed};
    }
    out = std::move(*response);
    reset();
    after_cr_ = cr;
    return {ParseStatus::complete, consumed};
  }
  return {ParseStatus::need_more, static_cast<std::size_t>(end - begin)};
}

std::optional<std::vector<Element>> parse_elements(std::string_view text, std::string* why) {
  ElementReader reader(text);
  std::vector<Element> out;
  if (!reader.list(out, 0, '\0')) {
    say(why, reader.why());
    return std::nullopt;
  }
  if (!reader.done()) {
    say(why, "unexpected text at column " + reader.column());
    return std::nullopt;
  }
  return out;
}

const Element* find_call(const std::vector<Element>& items, std::string_view name) noexcept {
  for (const auto& e : items)
    if (e.kind == Element::Kind::call && e.text == name) return &e;
  return nullptr;
}

std::optional<std::vector<double>> numbers_of(const Element& call) {
  std::vector<double> v;
  v.reserve(call.args.size());
  for (const auto& a : call.args) {
    if (a.kind != Element::Kind::number) return std::nullopt;
    v.push_back(a.number);
  }
  return v;
}

std::optional<PointData> parse_point(std::string_view data, std::string* why) {
  auto items = parse_elements(data, why);
  if (!items) return std::nullopt;
  PointData p;
  auto coordinate = [&](const char* name, double& out) {
    const Element* e = find_call(*items, name);
    if (!e) {
      say(why, std::string("no ") + name + "() in the point");
      return false;
    }
    auto v = numbers_of(*e);
    if (!v || v->size() != 1) {
      say(why, std::string(name) + "() must hold one number");
      return false;
    }
    out = (*v)[0];
    return true;
  };
  if (!coordinate("X", p.centre.x) || !coordinate("Y", p.centre.y) || !coordinate("Z", p.centre.z)) return std::nullopt;
  if (const Element* e = find_call(*items, "IJK")) {
    auto v = numbers_of(*e);
    if (!v || v->size() != 3) {
      say(why, "IJK() must hold three numbers");
      return std::nullopt;
    }
    // Scaled by the largest component first, so that tiny (denormal) or
    // huge components still give a unit vector.
    const double big = std::max({std::abs((*v)[0]), std::abs((*v)[1]), std::abs((*v)[2])});
    if (!(big > 0) || !std::isfinite(big)) {
      say(why, "IJK() has no norm");
      return std::nullopt;
    }
    const Vec3 s{(*v)[0] / big, (*v)[1] / big, (*v)[2] / big};
    const double n = std::sqrt(s.x * s.x + s.y * s.y + s.z * s.z);
    p.normal = Vec3{s.x / n, s.y / n, s.z / n};
  }
  if (const Element* e = find_call(*items, "ER")) {
    auto v = numbers_of(*e);
    if (!v || v->size() != 1 || !((*v)[0] >= 0)) {
      say(why, "ER() must hold one number >= 0");
      return std::nullopt;
    }
    p.radius = (*v)[0];
  }
  return p;
}

std::optional<std::vector<double>> parse_scan_numbers(std::string_view data, std::size_t fields, std::string* why) {
  auto items = parse_elements(data, why);
  if (!items) return std::nullopt;
  std::vector<double> v;
  v.reserve(items->size());
  for (const auto& e : *items) {
    if (e.kind != Element::Kind::number) {
      say(why, "a scan line holds bare numbers only");
      return std::nullopt;
    }
    v.push_back(e.number);
  }
  if (fields == 0 || v.empty() || v.size() % fields != 0) {
    say(why, std::to_string(v.size()) + " numbers are not a whole number of points of " + std::to_string(fields));
    return std::nullopt;
  }
  return v;
}

std::optional<std::string> parse_dme_version(std::string_view data) {
  auto items = parse_elements(data);
  if (!items) return std::nullopt;
  const Element* e = find_call(*items, "DMEVersion");
  if (!e || e->args.size() != 1) return std::nullopt;
  const Element& a = e->args[0];
  if (a.kind == Element::Kind::string || a.kind == Element::Kind::word) return a.text;
  if (a.kind == Element::Kind::number) return format_number(a.number);
  return std::nullopt;
}

std::optional<CommandLine> parse_command(std::string_view line, std::string* why) {
  line = trim(line);
  const auto space = line.find(' ');
  const auto tag = parse_tag(line.substr(0, space));
  if (!tag || space == std::string_view::npos) {
    say(why, "a command starts with a tag (five digits, or E and four digits) and a space");
    return std::nullopt;
  }
  auto items = parse_elements(line.substr(space + 1), why);
  if (!items) return std::nullopt;
  if (items->size() != 1 || (*items)[0].kind != Element::Kind::call) {
    say(why, "a command is one Name(arguments)");
    return std::nullopt;
  }
  CommandLine c;
  c.tag = *tag;
  c.name = std::move((*items)[0].text);
  c.args = std::move((*items)[0].args);
  return c;
}

std::string format_number(double value) {
  if (!std::isfinite(value)) return "0";
  if (value == 0) return "0";  // and never "-0"
  char b[48];
  // Micrometre resolution in the usual range, and never more than 16 digits.
  if (std::abs(value) >= 1e-3 && std::abs(value) < 1e9) {
    std::snprintf(b, sizeof b, "%.6f", value);
    std::string s = b;
    while (s.back() == '0') s.pop_back();
    if (s.back() == '.') s.pop_back();
    if (s == "-0") return "0";
    return s;
  }
  std::snprintf(b, sizeof b, "%.9e", value);
  return b;
}

const char* error_meaning(int code) noexcept {
  switch (code) {
    case 1: return "Illegal tag";
    case 6: return "Transaction aborted";
    case 7: return "Illegal character";
    case 8: return "Protocol error";
    case 500: return "Emergency stop";
    case 501: return "Unsupported command";
    case 502: return "Incorrect arguments";
    case 504: return "Argument out of range";
    case 508: return "Bad context";
    case 509: return "Bad argument";
    case 514: return "Use ClearAllErrors to continue";
    case 1000: return "Machine in error state";
    case 1001: return "Illegal touch";
    case 1003: return "No touch";
    case 1005: return "Error during home";
    case 1006: return "Surface not found";
    case 1008: return "Target outside the machine volume";
    case 1010: return "Vector has no norm";
    case 1502: return "Tool not found";
    case 2504: return "Collision";
  }
  return nullptr;
}

int default_severity(int code) noexcept {
  switch (code) {
    case 504: return 1;
    case 1: case 6: case 514: case 1001: case 1003: case 1006: case 1010: return 2;
    case 7: case 8: case 500: case 501: case 502: case 508: case 509: case 1000: case 1005: case 1008: case 1502:
    case 2504: return 3;
  }
  return -1;
}

}  // namespace lamina::drivers::ippdme
