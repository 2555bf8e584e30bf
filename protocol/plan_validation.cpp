#include "protocol/plan_validation.hpp"

#include <string>

namespace lamina::protocol {

namespace {

using nlohmann::json;

struct Position {
  std::size_t line = 1, column = 1;
};

Position position_of(std::string_view text, std::size_t offset) {
  Position p;
  for (std::size_t i = 0; i < offset && i < text.size(); ++i) {
    if (text[i] == '\n') ++p.line, p.column = 1;
    else ++p.column;
  }
  return p;
}

/// The line of each key of the top-level object. The text is valid JSON
/// (nlohmann parsed it first), so a small scan suffices: strings are
/// skipped whole, and a string at depth 1 followed by ':' is a key. A key
/// given twice keeps its last line, as the parsed object keeps its last value.
std::map<std::string, std::size_t> top_level_key_lines(std::string_view text) {
  std::map<std::string, std::size_t> lines;
  int depth = 0;
  std::size_t line = 1;
  for (std::size_t i = 0; i < text.size(); ++i) {
    const char c = text[i];
    if (c == '\n') {
      ++line;
    } else if (c == '{' || c == '[') {
      ++depth;
    } else if (c == '}' || c == ']') {
      --depth;
    } else if (c == '"') {
      const std::size_t begin = i;
      for (++i; i < text.size() && text[i] != '"'; ++i)
        if (text[i] == '\\') ++i;
      const std::size_t end = i + 1;  // one past the closing quote
      std::size_t next = end;
      while (next < text.size() && (text[next] == ' ' || text[next] == '\t' || text[next] == '\r' || text[next] == '\n'))
        ++next;
      if (depth == 1 && next < text.size() && text[next] == ':') {
        const json key = json::parse(text.substr(begin, end - begin), nullptr, false);
        if (key.is_string()) lines[key.get<std::string>()] = line;
      }
    }
  }
  return lines;
}

}  // namespace

std::variant<PlanRequest, FieldError> parse_plan_request(std::string_view body) {
  PlanRequest request;
  try {
    request.fields = json::parse(body);
  } catch (const json::parse_error& error) {
    const Position at = position_of(body, error.byte > 0 ? error.byte - 1 : 0);
    std::string what = error.what();
    // "[json.exception.parse_error.101] parse error at line 1, column 9: syntax error ..." -> "syntax error ..."
    if (const auto colon = what.find(": "); colon != std::string::npos) what = what.substr(colon + 2);
    return FieldError{"body", "request body:" + std::to_string(at.line) + ":" + std::to_string(at.column) +
                                  ": the body is not valid JSON: " + what};
  }
  if (!request.fields.is_object())
    return FieldError{"body", "request body:1: the plan must be a JSON object of [scan] fields, e.g. {\"levels\": 20}"};
  request.field_lines = top_level_key_lines(body);
  return request;
}

}  // namespace lamina::protocol
