#pragma once
// The settings that decide where a scan probes and how its hits become
// contours, as the journal's ScanStart keeps them (its `plan` text).
//
// A scan resumes with the settings it began with, not with whatever the
// config says after a restart: a plan given through the API, or a config
// edited while the daemon was down, would otherwise mix levels probed two
// ways in one skin, and the finished mesh would not be that of the scan
// that was started. A stylus of another radius or another machine kind
// cannot resume at all: the journaled hits are ball centres of the old
// stylus on the old machine.

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "daemon/config.hpp"
#include "protocol/plan.hpp"

namespace lamina::daemon {

/// {"z_min", "z_max", "scan": {...}, "probe": {...}, "machine": {"kind"}}.
nlohmann::json scan_settings(const Config& config);

/// The [scan] settings as the API shows them (status `plan`).
protocol::ScanPlan to_plan(const ScanConfig& scan);

struct SettingsRestore {
  bool resumable = true;
  std::vector<std::string> refused;    ///< why not: "probe.stylus_radius was 1, is now 2"
  std::vector<std::string> restored;   ///< what differed and was taken from the journal
};

/// Puts the journal's [scan] and probe motion settings into `config` and
/// says what differed. Text from before these settings were journaled (only
/// z_min and z_max) restores nothing and is resumable. Throws
/// nlohmann::json::exception or std::invalid_argument on malformed text.
SettingsRestore restore_scan_settings(const std::string& plan_text, Config& config);

}  // namespace lamina::daemon
