#pragma once
// The tokens file: one line per token, "<role> <sha256 hex of the token>",
// role viewer|operator; '#' comments and blank lines allowed. Only hashes are
// stored; the plain token is printed once by `laminactl token add`.

#include <filesystem>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "protocol/role.hpp"

namespace lamina::protocol {

/// A tokens file that cannot be read or has a bad line (message names file and line).
class TokensFileError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class TokenStore {
 public:
  struct Entry {
    Role role;
    std::string sha256_hex;  ///< 64 lowercase hex digits
  };

  TokenStore() = default;
  explicit TokenStore(std::vector<Entry> entries) : entries_(std::move(entries)) {}

  /// Parses the tokens file text; throws TokensFileError naming `source` and the line.
  static TokenStore parse(std::string_view text, const std::string& source = "tokens");
  /// Reads and parses a tokens file; throws TokensFileError.
  static TokenStore load(const std::filesystem::path& file);

  /// The role of `token`, or nullopt. Hashes the token (OpenSSL's SHA-256)
  /// and compares against every entry in constant time (CRYPTO_memcmp; no
  /// early exit on the first match either).
  std::optional<Role> role_of(std::string_view token) const;

  std::size_t size() const noexcept { return entries_.size(); }

 private:
  std::vector<Entry> entries_;
};

/// A new random token: 32 bytes from OpenSSL's CSPRNG (RAND_bytes), as 64
/// hex digits. Throws std::runtime_error when libcrypto cannot give them.
std::string generate_token();

/// Appends "<role> <sha256(token)>" to `file` (created with mode 0600 if
/// missing). Throws TokensFileError on I/O failure.
void append_token(const std::filesystem::path& file, Role role, std::string_view token);

}  // namespace lamina::protocol
