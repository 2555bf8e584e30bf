// Fuzzes the I++ DME response parser and the data decoders the driver runs
// on what a server sends: any bytes, split anywhere, are consumed in finite
// steps; every complete response keeps its bounds; a point or scan line that
// decodes holds finite numbers (and a unit IJK).
#include <cmath>
#include <cstdint>

#include "drivers/ippdme_parser.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace lamina::drivers::ippdme;
  if (size == 0) return 0;
  const std::size_t chunk = 1 + data[0] % 29;  // the first byte picks the read size
  const char* bytes = reinterpret_cast<const char*>(data) + 1;
  const std::size_t n = size - 1;
  ResponseParser parser;
  for (std::size_t at = 0; at < n; at += chunk) {
    const char* p = bytes + at;
    const char* end = bytes + (at + chunk < n ? at + chunk : n);
    while (p != end) {
      Response r;
      const auto result = parser.parse(p, end, r);
      if (result.consumed == 0 || result.consumed > static_cast<std::size_t>(end - p)) __builtin_trap();
      p += result.consumed;
      if (result.status == ParseStatus::bad && parser.bad_line().size() > 80) __builtin_trap();
      if (result.status != ParseStatus::complete) continue;
      if (r.data.size() > k_max_line_length) __builtin_trap();
      if (r.tag.number > (r.tag.event ? 9999u : 99999u) || (!r.tag.event && r.tag.number == 0)) __builtin_trap();
      if (r.marker == Marker::error && (r.error.severity < 0 || r.error.severity > 9 || r.error.code < 0 || r.error.code > 9999))
        __builtin_trap();
      if (r.marker != Marker::data) continue;
      if (auto point = parse_point(r.data)) {
        const auto& c = point->centre;
        if (!std::isfinite(c.x) || !std::isfinite(c.y) || !std::isfinite(c.z)) __builtin_trap();
        if (point->normal) {
          const auto& v = *point->normal;
          if (std::abs(std::sqrt(v.x * v.x + v.y * v.y + v.z * v.z) - 1) > 1e-9) __builtin_trap();
        }
        if (point->radius && !(*point->radius >= 0 && std::isfinite(*point->radius))) __builtin_trap();
      }
      if (auto numbers = parse_scan_numbers(r.data, 6)) {
        if (numbers->size() % 6 != 0) __builtin_trap();
        for (double v : *numbers)
          if (!std::isfinite(v)) __builtin_trap();
      }
      (void)parse_dme_version(r.data);
    }
  }
  return 0;
}
