#include "protocol/status.hpp"

#include <array>
#include <set>

namespace lamina::protocol {

using nlohmann::json;

namespace {
constexpr std::array<const char*, 8> k_state_names = {"idle",     "homing", "scanning", "paused",
                                                      "refining", "done",   "aborted",  "fault"};
}  // namespace

const char* to_string(ScanState state) noexcept { return k_state_names[static_cast<std::size_t>(state)]; }

std::optional<ScanState> parse_scan_state(std::string_view text) noexcept {
  for (std::size_t i = 0; i < k_state_names.size(); ++i)
    if (text == k_state_names[i]) return static_cast<ScanState>(i);
  return std::nullopt;
}

void to_json(json& out, const StatusSnapshot& status) {
  out = json{
      {"state", to_string(status.state)},
      {"scan_id", status.scan_id},
      {"levels_done", status.levels_done},
      {"levels_planned", status.levels_planned},
      {"hits", status.hits},
      {"current_level_z", nullptr},
      {"device_state", status.device_state},
      {"device",
       {{"kind", status.device.kind},
        {"driver", status.device.driver},
        {"endpoint", status.device.endpoint},
        {"name", status.device.name}}},
      {"mesh_revision", status.mesh_revision},
      {"warnings", status.warnings},
      {"machine_time_s", status.machine_time_s},
  };
  if (status.current_level_z_mm) out["current_level_z"] = *status.current_level_z_mm;
  if (status.device_position) out["device_position"] = *status.device_position;
  if (status.remaining_machine_time_s) out["remaining_machine_time_s"] = *status.remaining_machine_time_s;
  if (status.plan) out["plan"] = *status.plan;
  if (!status.fault_reason.empty()) out["fault_reason"] = status.fault_reason;
  if (status.extra.is_object())
    for (const auto& [key, value] : status.extra.items())
      if (!out.contains(key)) out[key] = value;
}

void from_json(const json& in, StatusSnapshot& status) {
  static const std::set<std::string> k_known = {
      "state",  "scan_id",  "levels_done",    "levels_planned",           "hits", "current_level_z", "device_state",
      "device", "mesh_revision", "warnings", "machine_time_s", "remaining_machine_time_s", "plan", "fault_reason",
      "device_position"};
  StatusSnapshot s;
  const auto state = parse_scan_state(in.at("state").get<std::string>());
  if (!state) throw json::other_error::create(501, "unknown state " + in.at("state").dump(), &in);
  s.state = *state;
  in.at("scan_id").get_to(s.scan_id);
  in.at("levels_done").get_to(s.levels_done);
  in.at("levels_planned").get_to(s.levels_planned);
  in.at("hits").get_to(s.hits);
  if (in.contains("current_level_z") && !in.at("current_level_z").is_null())
    s.current_level_z_mm = in.at("current_level_z").get<double>();
  s.device_state = in.value("device_state", std::string());
  if (in.contains("device") && in.at("device").is_object()) {
    const json& d = in.at("device");
    s.device = {d.value("kind", ""), d.value("driver", ""), d.value("endpoint", ""), d.value("name", "")};
  }
  if (in.contains("device_position") && !in.at("device_position").is_null())
    s.device_position = in.at("device_position").get<std::array<double, 3>>();
  s.mesh_revision = in.value("mesh_revision", std::uint64_t{0});
  if (in.contains("warnings")) in.at("warnings").get_to(s.warnings);
  s.machine_time_s = in.value("machine_time_s", 0.0);
  if (in.contains("remaining_machine_time_s") && !in.at("remaining_machine_time_s").is_null())
    s.remaining_machine_time_s = in.at("remaining_machine_time_s").get<double>();
  if (in.contains("plan") && !in.at("plan").is_null()) s.plan = in.at("plan").get<ScanPlan>();
  s.fault_reason = in.value("fault_reason", std::string());
  for (const auto& [key, value] : in.items())
    if (!k_known.count(key)) s.extra[key] = value;
  status = std::move(s);
}

}  // namespace lamina::protocol
