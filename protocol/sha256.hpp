#pragma once
// SHA-256 (FIPS 180-4), for the hashed tokens file. No OpenSSL in the
// dependency set; this is small and tested against the FIPS 180-2 vectors.

#include <array>
#include <cstdint>
#include <string>
#include <string_view>

namespace lamina::protocol {

class Sha256 {
 public:
  Sha256();
  void update(const void* data, std::size_t size);
  void update(std::string_view text) { update(text.data(), text.size()); }
  std::array<std::uint8_t, 32> finish();

 private:
  void compress(const std::uint8_t* block);
  std::array<std::uint32_t, 8> state_;
  std::array<std::uint8_t, 64> buffer_{};
  std::size_t buffered_ = 0;
  std::uint64_t total_bytes_ = 0;
};

/// Lowercase hex SHA-256 of `text`.
std::string sha256_hex(std::string_view text);

}  // namespace lamina::protocol
