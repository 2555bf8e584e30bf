#include "protocol/scan_service.hpp"

#include <array>

namespace lamina::protocol {

namespace {
constexpr std::array<const char*, 8> k_state_names = {"idle",     "homing", "scanning", "paused",
                                                      "refining", "done",   "aborted",  "fault"};
constexpr std::array<const char*, 4> k_format_names = {"ply", "stl", "obj", "off"};
}  // namespace

const char* to_string(ScanState state) noexcept { return k_state_names[static_cast<std::size_t>(state)]; }

std::optional<ScanState> parse_scan_state(std::string_view text) noexcept {
  for (std::size_t i = 0; i < k_state_names.size(); ++i)
    if (text == k_state_names[i]) return static_cast<ScanState>(i);
  return std::nullopt;
}

const char* to_string(MeshFormat format) noexcept { return k_format_names[static_cast<std::size_t>(format)]; }

std::optional<MeshFormat> parse_mesh_format(std::string_view text) noexcept {
  for (std::size_t i = 0; i < k_format_names.size(); ++i)
    if (text == k_format_names[i]) return static_cast<MeshFormat>(i);
  return std::nullopt;
}

const char* content_type(MeshFormat format) noexcept {
  switch (format) {
    case MeshFormat::ply: return "application/x-ply";
    case MeshFormat::stl: return "model/stl";
    case MeshFormat::obj: return "model/obj";
    case MeshFormat::off: return "application/x-off";
  }
  return "application/octet-stream";
}

const char* to_string(ServiceErrorKind kind) noexcept {
  switch (kind) {
    case ServiceErrorKind::invalid_argument: return "invalid_argument";
    case ServiceErrorKind::not_found: return "not_found";
    case ServiceErrorKind::conflict: return "conflict";
    case ServiceErrorKind::unprocessable: return "unprocessable";
    case ServiceErrorKind::unavailable: return "unavailable";
    case ServiceErrorKind::internal: return "internal";
  }
  return "internal";
}

int to_http_status(ServiceErrorKind kind) noexcept {
  switch (kind) {
    case ServiceErrorKind::invalid_argument: return 400;
    case ServiceErrorKind::not_found: return 404;
    case ServiceErrorKind::conflict: return 409;
    case ServiceErrorKind::unprocessable: return 422;
    case ServiceErrorKind::unavailable: return 503;
    case ServiceErrorKind::internal: return 500;
  }
  return 500;
}

nlohmann::json to_json(const StatusSnapshot& status) {
  nlohmann::json out = {
      {"state", to_string(status.state)},
      {"scan_id", status.scan_id},
      {"levels_done", status.levels_done},
      {"levels_planned", status.levels_planned},
      {"hits", status.hits},
      {"current_level_z", nullptr},
      {"device_state", status.device_state},
      {"mesh_revision", status.mesh_revision},
      {"warnings", status.warnings},
  };
  if (status.current_level_z_mm) out["current_level_z"] = *status.current_level_z_mm;
  if (!status.fault_reason.empty()) out["fault_reason"] = status.fault_reason;
  if (status.extra.is_object())
    for (const auto& [key, value] : status.extra.items())
      if (!out.contains(key)) out[key] = value;  // the documented fields win
  return out;
}

}  // namespace lamina::protocol
