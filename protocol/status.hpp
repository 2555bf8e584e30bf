#pragma once
// What GET /api/v1/status shows (DESIGN.md section 4.3), as one type with
// one to_json/from_json: the daemon and the fake service fill it, laminactl
// reads it back, protocol/schema/lamina-api.schema.json describes its JSON.

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json.hpp>

#include "protocol/plan.hpp"

namespace lamina::protocol {

/// Scan states, as DESIGN.md section 4.3 spells them.
enum class ScanState { idle, homing, scanning, paused, refining, done, aborted, fault };
const char* to_string(ScanState state) noexcept;
std::optional<ScanState> parse_scan_state(std::string_view text) noexcept;

/// The machine the daemon drives: status `device`.
struct DeviceSummary {
  std::string kind;      ///< "table" | "arm"
  std::string driver;    ///< "sim" | "grbl" | "modbus" | "arm" | ...
  std::string endpoint;  ///< where it is reached: "/dev/ttyUSB0", "127.0.0.1:1502", "in-process"
  std::string name;      ///< what the driver calls it once open, e.g. "grbl 1.1h on /dev/ttyUSB0"
};

/// A copy the daemon takes under its lock.
struct StatusSnapshot {
  ScanState state = ScanState::idle;
  std::string scan_id;                       ///< empty before the first scan
  int levels_done = 0;
  int levels_planned = 0;
  std::uint64_t hits = 0;                    ///< accepted probe hits of this scan
  std::optional<double> current_level_z_mm;  ///< the level being probed, if any
  std::string device_state;                  ///< e.g. "idle", "probing", "disconnected: ..."
  DeviceSummary device;
  std::optional<std::array<double, 3>> device_position;  ///< the stylus ball centre, machine mm
  std::uint64_t mesh_revision = 0;           ///< 0: no mesh yet
  std::vector<std::string> warnings;
  std::string fault_reason;                  ///< set when state == fault
  double machine_time_s = 0;                 ///< machine time of this scan so far
  std::optional<double> remaining_machine_time_s;  ///< estimated, once a level is done
  std::optional<ScanPlan> plan;              ///< the plan in force (of the last scan started), as applied
  /// Fields that have no member here yet, merged into the JSON as they are
  /// (the documented fields win on a clash).
  nlohmann::json extra = nlohmann::json::object();
};

void to_json(nlohmann::json& out, const StatusSnapshot& status);
/// Reads the JSON of to_json; fields it does not know go into `extra`.
/// Throws nlohmann::json::exception on a missing or mistyped field.
void from_json(const nlohmann::json& in, StatusSnapshot& status);

}  // namespace lamina::protocol
