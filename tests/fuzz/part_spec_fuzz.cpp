// Fuzzes the --object parser: any input either parses or throws PartSpecError.
#include <cstdint>
#include <string_view>

#include "sim/part_spec.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  try {
    const auto spec = lamina::sim::parse_part_spec(text);
    for (double p : spec.parameters)
      if (!(p > 0)) __builtin_trap();  // the parser promised positive finite mm
  } catch (const lamina::sim::PartSpecError&) {
  }
  return 0;
}
