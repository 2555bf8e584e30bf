#include "protocol/plan_validation.hpp"

#include <array>
#include <cmath>
#include <string_view>

namespace lamina::protocol {

namespace {

using nlohmann::json;

bool is_finite_number(const json& value) { return value.is_number() && std::isfinite(value.get<double>()); }

std::optional<FieldError> number_field(const json& plan, const char* name, bool positive) {
  if (!plan.contains(name)) return std::nullopt;
  const json& value = plan.at(name);
  if (!is_finite_number(value)) return FieldError{name, "must be a finite number (mm)"};
  if (positive && !(value.get<double>() > 0)) return FieldError{name, "must be greater than 0"};
  return std::nullopt;
}

std::optional<FieldError> vector_field(const json& plan, const char* name, std::size_t size) {
  if (!plan.contains(name)) return std::nullopt;
  const json& value = plan.at(name);
  if (!value.is_array() || value.size() != size)
    return FieldError{name, "must be an array of " + std::to_string(size) + " numbers"};
  for (std::size_t i = 0; i < size; ++i)
    if (!is_finite_number(value[i]))
      return FieldError{std::string(name) + "[" + std::to_string(i) + "]", "must be a finite number"};
  return std::nullopt;
}

std::optional<FieldError> integer_field(const json& plan, const char* name, long long min, long long max) {
  if (!plan.contains(name)) return std::nullopt;
  const json& value = plan.at(name);
  if (!value.is_number_integer() || value.get<long long>() < min || value.get<long long>() > max)
    return FieldError{name, "must be an integer from " + std::to_string(min) + " to " + std::to_string(max)};
  return std::nullopt;
}

constexpr std::array<std::string_view, 11> k_fields = {
    "normal", "z_min", "z_max", "spacing", "levels", "strategy", "point_spacing",
    "region_min", "region_max", "adaptive", "max_refine_depth"};

}  // namespace

std::optional<FieldError> validate_plan(const json& plan) {
  if (!plan.is_object()) return FieldError{"body", "the plan must be a JSON object"};
  for (const auto& item : plan.items()) {
    bool known = false;
    for (std::string_view field : k_fields) known = known || item.key() == field;
    if (!known) return FieldError{item.key(), "unknown field"};
  }
  for (const char* name : {"z_min", "z_max"})
    if (auto error = number_field(plan, name, false)) return error;
  for (const char* name : {"spacing", "point_spacing"})
    if (auto error = number_field(plan, name, true)) return error;
  if (auto error = integer_field(plan, "levels", 1, 100000)) return error;
  if (auto error = integer_field(plan, "max_refine_depth", 0, 16)) return error;
  if (auto error = vector_field(plan, "normal", 3)) return error;
  if (auto error = vector_field(plan, "region_min", 2)) return error;
  if (auto error = vector_field(plan, "region_max", 2)) return error;

  if (plan.contains("spacing") && plan.contains("levels"))
    return FieldError{"levels", "give either spacing or levels, not both"};
  if (plan.contains("z_min") && plan.contains("z_max") && !(plan["z_max"].get<double>() > plan["z_min"].get<double>()))
    return FieldError{"z_max", "must be greater than z_min"};
  if (plan.contains("normal")) {
    const json& n = plan["normal"];
    const double length = std::hypot(n[0].get<double>(), n[1].get<double>(), n[2].get<double>());
    if (!(length > 1e-9)) return FieldError{"normal", "must not be the zero vector"};
  }
  if (plan.contains("region_min") && plan.contains("region_max"))
    for (std::size_t i = 0; i < 2; ++i)
      if (!(plan["region_max"][i].get<double>() > plan["region_min"][i].get<double>()))
        return FieldError{"region_max[" + std::to_string(i) + "]", "must be greater than region_min[" +
                                                                      std::to_string(i) + "]"};
  if (plan.contains("strategy")) {
    const json& strategy = plan["strategy"];
    if (!strategy.is_string() || (strategy != "contour-follow" && strategy != "radial" && strategy != "trace"))
      return FieldError{"strategy", "must be one of contour-follow, radial, trace"};
  }
  if (plan.contains("adaptive") && !plan["adaptive"].is_boolean())
    return FieldError{"adaptive", "must be true or false"};
  return std::nullopt;
}

}  // namespace lamina::protocol
