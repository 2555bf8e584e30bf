#pragma once
// CRC-32 of the journal's records (IEEE 802.3, as zlib and PNG use:
// reflected polynomial 0xEDB88320, initial value and final xor 0xFFFFFFFF;
// check value crc32("123456789") = 0xCBF43926), computed by zlib (Debian's
// zlib1g-dev). It is the CRC journals have always carried, so every
// existing journal still reads.

#include <cstddef>
#include <cstdint>

namespace lamina::daemon {

/// Continue a CRC over more bytes: crc32(b, crc32(a)) == crc32(a + b).
std::uint32_t crc32(const void* data, std::size_t size, std::uint32_t previous = 0) noexcept;

}  // namespace lamina::daemon
