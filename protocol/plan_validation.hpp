#pragma once
// Field-by-field validation of the scan plan POSTed to /api/v1/scan. The
// fields mirror the [scan] table of the config (DESIGN.md section 4.7); every
// field is optional (the daemon fills the rest from its config), unknown
// fields are refused so a typo is not silently ignored.

#include <optional>
#include <string>

#include <nlohmann/json.hpp>

namespace lamina::protocol {

struct FieldError {
  std::string field;    ///< e.g. "z_max", "region_min[1]"
  std::string message;  ///< e.g. "must be greater than z_min"
};

/// nullopt when `plan` is acceptable.
std::optional<FieldError> validate_plan(const nlohmann::json& plan);

}  // namespace lamina::protocol
