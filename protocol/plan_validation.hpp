#pragma once
// The body of POST /api/v1/scan, read as far as protocol/ can: valid JSON,
// one object, and the line each of its fields stands on. Its fields are
// then checked by the daemon with the very reader of the config's [scan]
// table (daemon/config.hpp, apply_plan), so a posted plan and the config
// file get the same limits and the same errors: the option, the line,
// "did you mean".

#include <cstddef>
#include <map>
#include <string>
#include <string_view>
#include <variant>

#include <nlohmann/json.hpp>

namespace lamina::protocol {

struct FieldError {
  std::string field;    ///< e.g. "z_max", or "body" for the JSON itself
  std::string message;  ///< e.g. "must be greater than z_min"
};

/// A posted plan: its fields (a JSON object, any subset of [scan]) and
/// the 1-based line of each top-level field in the body.
struct PlanRequest {
  nlohmann::json fields = nlohmann::json::object();
  std::map<std::string, std::size_t> field_lines;
  std::size_t line_of(const std::string& field) const {
    const auto it = field_lines.find(field);
    return it == field_lines.end() ? 1 : it->second;
  }
};

/// Parses a plan body. A syntax error names field "body" and its line and
/// column; so does a body that is not one JSON object.
std::variant<PlanRequest, FieldError> parse_plan_request(std::string_view body);

}  // namespace lamina::protocol
