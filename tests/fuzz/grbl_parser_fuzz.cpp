// Fuzzes the GRBL reply parser: any bytes, split anywhere, are consumed in
// finite steps, and every complete message holds finite numbers.
#include <cmath>
#include <cstdint>

#include "drivers/grbl_parser.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace lamina::drivers::grbl;
  if (size == 0) return 0;
  const std::size_t chunk = 1 + data[0] % 17;  // the first byte picks the read size
  const char* bytes = reinterpret_cast<const char*>(data) + 1;
  const std::size_t n = size - 1;
  ReplyParser parser;
  for (std::size_t at = 0; at < n; at += chunk) {
    const char* p = bytes + at;
    const char* end = bytes + (at + chunk < n ? at + chunk : n);
    while (p != end) {
      Message m;
      const auto r = parser.parse(p, end, m);
      if (r.consumed == 0 || r.consumed > static_cast<std::size_t>(end - p)) __builtin_trap();
      p += r.consumed;
      if (r.status == ParseStatus::complete) {
        const auto& q = m.kind == MessageKind::probe ? m.probe_position : m.status.machine_position;
        if (!std::isfinite(q.x) || !std::isfinite(q.y) || !std::isfinite(q.z)) __builtin_trap();
        if (m.text.size() > k_max_line_length) __builtin_trap();
      }
    }
  }
  return 0;
}
