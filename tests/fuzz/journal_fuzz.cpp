// Fuzzes journal replay: any bytes give the complete records they hold and
// the length of the tail dropped, never a crash; re-encoding the records
// gives back exactly the bytes they were read from.
//
// Mutated bytes almost never keep a right CRC, so on their own they stop at
// the frame. The same bytes are therefore also framed as one record with a
// right length and CRC, which sends them through the payload decoder.
#include <cstdint>
#include <cstring>
#include <vector>

#include "daemon/crc32.hpp"
#include "daemon/journal.hpp"

namespace {

namespace journal = lamina::daemon::journal;

void check(bool condition) {
  if (!condition) __builtin_trap();
}

/// The journal's invariants for one byte image.
void check_image(const std::uint8_t* data, std::size_t size) {
  const journal::Scan scan = journal::scan(data, size);
  check(scan.valid_bytes + scan.dropped_bytes == size);
  if (scan.bad_magic) {
    check(scan.records.empty() && scan.valid_bytes == 0);
    return;
  }
  std::vector<std::uint8_t> again(std::begin(journal::k_magic), std::end(journal::k_magic));
  for (const auto& record : scan.records) journal::encode(record, again);
  if (scan.valid_bytes >= sizeof journal::k_magic) {
    check(again.size() == scan.valid_bytes && std::memcmp(again.data(), data, again.size()) == 0);
  } else {
    check(scan.records.empty());
  }
}

void put_u32(std::vector<std::uint8_t>& out, std::size_t at, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) out[at + static_cast<std::size_t>(i)] = static_cast<std::uint8_t>(v >> (8 * i));
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  check_image(data, size);

  // The bytes as the type and payload of one record with a right frame.
  if (size == 0 || size > journal::k_max_length) return 0;
  std::vector<std::uint8_t> framed(std::begin(journal::k_magic), std::end(journal::k_magic));
  const std::size_t at = framed.size();
  framed.resize(at + journal::k_header_bytes);
  framed.insert(framed.end(), data, data + size);
  const auto length = static_cast<std::uint32_t>(size);
  put_u32(framed, at, length);
  put_u32(framed, at + 4, lamina::daemon::crc32(data, size, lamina::daemon::crc32(&framed[at], 4)));
  check_image(framed.data(), framed.size());
  return 0;
}
