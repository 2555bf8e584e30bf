#include "protocol/role.hpp"

namespace lamina::protocol {

const char* to_string(Role role) noexcept { return role == Role::operator_ ? "operator" : "viewer"; }

std::optional<Role> parse_role(std::string_view text) noexcept {
  if (text == "viewer") return Role::viewer;
  if (text == "operator") return Role::operator_;
  return std::nullopt;
}

}  // namespace lamina::protocol
