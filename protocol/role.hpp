#pragma once
// Token roles of the HTTP API (DESIGN.md section 4.3).

#include <optional>
#include <string_view>

namespace lamina::protocol {

enum class Role {
  viewer,    ///< may GET
  operator_, ///< may also POST, i.e. move the machine
};

const char* to_string(Role role) noexcept;
std::optional<Role> parse_role(std::string_view text) noexcept;

/// Whether `role` may use an endpoint that needs `required`.
constexpr bool allows(Role role, Role required) noexcept {
  return role == Role::operator_ || required == Role::viewer;
}

}  // namespace lamina::protocol
