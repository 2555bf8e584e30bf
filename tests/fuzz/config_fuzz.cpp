// Fuzzes the config loader: any text either loads or throws ConfigError
// naming an option and a line; nothing else escapes and nothing crashes.
// The same bytes as a plan posted to the API (JSON) go through the same
// [scan] reader, with the same promises.
#include <cstdint>
#include <string_view>
#include <variant>

#include "daemon/config.hpp"
#include "protocol/plan_validation.hpp"

namespace {

void check_scan(const lamina::daemon::ScanConfig& scan) {
  if (!(scan.z_min < scan.z_max)) __builtin_trap();
  if (scan.spacing.has_value() == scan.levels.has_value()) __builtin_trap();
  if (!(scan.point_spacing > 0)) __builtin_trap();
  if (scan.levels && (*scan.levels < 2 || *scan.levels > 100000)) __builtin_trap();
  if (scan.spacing && (scan.z_max - scan.z_min) / *scan.spacing > 100000) __builtin_trap();
}

}  // namespace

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
  static const auto defaults = lamina::daemon::parse_config("", "/fuzz/config.toml");
  const auto plan = lamina::protocol::parse_plan_request(text);
  if (const auto* request = std::get_if<lamina::protocol::PlanRequest>(&plan)) {
    try {
      check_scan(lamina::daemon::apply_plan(defaults, *request));
    } catch (const lamina::daemon::ConfigError& e) {
      if (e.line() == 0 || e.option().empty()) __builtin_trap();  // every plan error names its field and line
    }
  }
  return 0;
}
