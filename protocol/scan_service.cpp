#include "protocol/scan_service.hpp"

#include <array>

namespace lamina::protocol {

namespace {
constexpr std::array<const char*, 4> k_format_names = {"ply", "stl", "obj", "off"};
}  // namespace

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
    case ServiceErrorKind::invalid_argument: return "bad_request";  // the router's own 400s say so too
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

}  // namespace lamina::protocol
