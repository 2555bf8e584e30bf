// Fuzzes the arm stream parser: any bytes, split anywhere, are consumed in
// finite steps; every sample has finite coordinates and a timestamp >= 0.
#include <cmath>
#include <cstdint>

#include "drivers/arm_parser.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace lamina::drivers::arm;
  if (size == 0) return 0;
  const std::size_t chunk = 1 + data[0] % 17;
  const char* bytes = reinterpret_cast<const char*>(data) + 1;
  const std::size_t n = size - 1;
  StreamParser parser;
  for (std::size_t at = 0; at < n; at += chunk) {
    const char* p = bytes + at;
    const char* end = bytes + (at + chunk < n ? at + chunk : n);
    while (p != end) {
      Line line;
      const auto r = parser.parse(p, end, line);
      if (r.consumed == 0 || r.consumed > static_cast<std::size_t>(end - p)) __builtin_trap();
      p += r.consumed;
      if (r.status == ParseStatus::complete && line.kind == LineKind::sample) {
        const auto& s = line.sample;
        if (!(s.t_ms >= 0) || !std::isfinite(s.position.x) || !std::isfinite(s.position.y) ||
            !std::isfinite(s.position.z))
          __builtin_trap();
      }
    }
  }
  return 0;
}
