// Fuzzes the config loader: any text either loads or throws ConfigError
// naming an option and a line; nothing else escapes and nothing crashes.
#include <cstdint>
#include <string_view>

#include "daemon/config.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  try {
    const auto config = lamina::daemon::parse_config(text, "/fuzz/config.toml");
    // What loads keeps the promises the rest of the daemon relies on.
    const auto& e = config.machine.envelope;
    if (!(e.min.x < e.max.x && e.min.y < e.max.y && e.min.z < e.max.z)) __builtin_trap();
    if (!(config.scan.z_min < config.scan.z_max)) __builtin_trap();
    if (config.scan.spacing.has_value() == config.scan.levels.has_value()) __builtin_trap();
    if (!(config.scan.point_spacing > 0)) __builtin_trap();
  } catch (const lamina::daemon::ConfigError&) {
  }
  return 0;
}
