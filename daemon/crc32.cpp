#include "daemon/crc32.hpp"

#include <zlib.h>

namespace lamina::daemon {

std::uint32_t crc32(const void* data, std::size_t size, std::uint32_t previous) noexcept {
  // zlib's crc32_z takes a size_t length and continues from `previous` the
  // same way (0 starts a CRC).
  return static_cast<std::uint32_t>(::crc32_z(previous, static_cast<const Bytef*>(data), size));
}

}  // namespace lamina::daemon
