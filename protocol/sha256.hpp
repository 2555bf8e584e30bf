#pragma once
// SHA-256 for the hashed tokens file, from OpenSSL's libcrypto (Debian's
// libssl-dev): the vetted implementation, not one of our own.

#include <array>
#include <cstdint>
#include <string>
#include <string_view>

namespace lamina::protocol {

/// The SHA-256 digest of `text`. Throws std::runtime_error if libcrypto fails.
std::array<std::uint8_t, 32> sha256(std::string_view text);

/// Lowercase hex SHA-256 of `text`.
std::string sha256_hex(std::string_view text);

}  // namespace lamina::protocol
