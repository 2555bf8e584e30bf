// Fuzzes journal replay: any bytes give the complete records they hold and
// the length of the tail dropped, never a crash; re-encoding the records
// gives back exactly the bytes they were read from.
#include <cstdint>
#include <cstring>
#include <vector>

#include "daemon/journal.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  namespace journal = lamina::daemon::journal;
  const journal::Scan scan = journal::scan(data, size);
  if (scan.valid_bytes + scan.dropped_bytes != size) __builtin_trap();
  if (scan.bad_magic) {
    if (!scan.records.empty() || scan.valid_bytes != 0) __builtin_trap();
    return 0;
  }
  std::vector<std::uint8_t> again(std::begin(journal::k_magic), std::end(journal::k_magic));
  for (const auto& record : scan.records) journal::encode(record, again);
  if (scan.valid_bytes >= sizeof journal::k_magic) {
    if (again.size() != scan.valid_bytes || std::memcmp(again.data(), data, again.size()) != 0) __builtin_trap();
  } else if (!scan.records.empty()) {
    __builtin_trap();
  }
  return 0;
}
