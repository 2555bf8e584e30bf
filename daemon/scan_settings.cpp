#include "daemon/scan_settings.hpp"

#include <array>
#include <cstdio>
#include <stdexcept>

namespace lamina::daemon {

using nlohmann::json;

namespace {

json vec3(const drivers::Vec3& v) { return json::array({v.x, v.y, v.z}); }
drivers::Vec3 to_vec3(const json& j) { return {j.at(0).get<double>(), j.at(1).get<double>(), j.at(2).get<double>()}; }

std::string text(const json& j) {
  if (j.is_number_float()) {
    char buffer[32];
    std::snprintf(buffer, sizeof buffer, "%g", j.get<double>());
    return buffer;
  }
  return j.dump();
}

/// Takes `key` of `from` into `value` through `get`, noting a difference.
template <class T, class Get, class Put>
void take(const json& from, const char* table, const char* key, T& value, Get get, Put put,
          std::vector<std::string>& restored) {
  if (!from.contains(key)) return;
  const json now = put(value);
  const json then = from.at(key);
  if (now == then) return;
  restored.push_back(std::string(table) + "." + key + " = " + text(then) + " (the config now says " + text(now) + ")");
  value = get(then);
}

}  // namespace

protocol::ScanPlan to_plan(const ScanConfig& s) {
  protocol::ScanPlan plan;
  plan.normal = {s.normal.x, s.normal.y, s.normal.z};
  plan.z_min = s.z_min;
  plan.z_max = s.z_max;
  plan.spacing = s.spacing;
  plan.levels = s.levels;
  plan.strategy = to_string(s.strategy);
  plan.point_spacing = s.point_spacing;
  plan.region_min = {s.region_min[0], s.region_min[1]};
  plan.region_max = {s.region_max[0], s.region_max[1]};
  plan.adaptive = s.adaptive;
  plan.max_refine_depth = s.max_refine_depth;
  plan.gap_factor = s.gap_factor;
  plan.outlier_distance = s.outlier_distance;
  plan.curvature_spacing = s.curvature_spacing;
  return plan;
}

json scan_settings(const Config& config) {
  const auto& s = config.scan;
  const auto& p = config.probe;
  return {
      {"z_min", s.z_min},
      {"z_max", s.z_max},
      {"scan",
       {{"normal", vec3(s.normal)},
        {"z_min", s.z_min},
        {"z_max", s.z_max},
        {"spacing", s.spacing ? json(*s.spacing) : json(nullptr)},
        {"levels", s.levels ? json(*s.levels) : json(nullptr)},
        {"strategy", to_string(s.strategy)},
        {"point_spacing", s.point_spacing},
        {"region_min", {s.region_min[0], s.region_min[1]}},
        {"region_max", {s.region_max[0], s.region_max[1]}},
        {"adaptive", s.adaptive},
        {"max_refine_depth", s.max_refine_depth},
        {"gap_factor", s.gap_factor},
        {"outlier_distance", s.outlier_distance},
        {"curvature_spacing", s.curvature_spacing},
        {"min_feature", s.min_feature}}},
      {"probe",
       {{"stylus_radius", p.stylus_radius},
        {"approach", p.approach},
        {"search", p.search},
        {"retract", p.retract},
        {"touch_feed_mm_per_min", p.touch_feed_mm_per_min}}},
      {"machine", {{"kind", config.machine.kind == drivers::MachineKind::arm ? "arm" : "table"}}},
  };
}

SettingsRestore restore_scan_settings(const std::string& plan_text, Config& config) {
  SettingsRestore result;
  const json plan = json::parse(plan_text);
  if (!plan.contains("scan")) return result;  // journaled before the settings were

  const json now = scan_settings(config);
  if (plan.contains("machine") && plan.at("machine").at("kind") != now.at("machine").at("kind"))
    result.refused.push_back("machine.kind was " + plan.at("machine").at("kind").get<std::string>() + ", is now " +
                             now.at("machine").at("kind").get<std::string>());
  if (plan.contains("probe") && plan.at("probe").contains("stylus_radius") &&
      plan.at("probe").at("stylus_radius") != now.at("probe").at("stylus_radius"))
    result.refused.push_back("probe.stylus_radius was " + text(plan.at("probe").at("stylus_radius")) + ", is now " +
                             text(now.at("probe").at("stylus_radius")));
  if (!result.refused.empty()) {
    result.resumable = false;
    return result;
  }

  auto number = [](const json& j) { return j.get<double>(); };
  auto as_json = [](double v) { return json(v); };
  auto& r = result.restored;
  const json& s = plan.at("scan");
  auto& scan = config.scan;
  take(s, "scan", "normal", scan.normal, to_vec3, vec3, r);
  take(s, "scan", "z_min", scan.z_min, number, as_json, r);
  take(s, "scan", "z_max", scan.z_max, number, as_json, r);
  take(s, "scan", "spacing", scan.spacing,
       [](const json& j) { return j.is_null() ? std::optional<double>() : std::optional<double>(j.get<double>()); },
       [](const std::optional<double>& v) { return v ? json(*v) : json(nullptr); }, r);
  take(s, "scan", "levels", scan.levels,
       [](const json& j) { return j.is_null() ? std::optional<int>() : std::optional<int>(j.get<int>()); },
       [](const std::optional<int>& v) { return v ? json(*v) : json(nullptr); }, r);
  take(s, "scan", "strategy", scan.strategy,
       [](const json& j) {
         const auto name = j.get<std::string>();
         if (name == "radial") return ScanStrategy::radial;
         if (name == "trace") return ScanStrategy::trace;
         if (name == "contour-follow") return ScanStrategy::contour_follow;
         throw std::invalid_argument("unknown strategy \"" + name + "\"");
       },
       [](ScanStrategy v) { return json(to_string(v)); }, r);
  take(s, "scan", "point_spacing", scan.point_spacing, number, as_json, r);
  std::array<double, 2> region_min{scan.region_min[0], scan.region_min[1]};
  std::array<double, 2> region_max{scan.region_max[0], scan.region_max[1]};
  auto pair = [](const json& j) { return std::array<double, 2>{j.at(0).get<double>(), j.at(1).get<double>()}; };
  auto pair_json = [](const std::array<double, 2>& v) { return json::array({v[0], v[1]}); };
  take(s, "scan", "region_min", region_min, pair, pair_json, r);
  take(s, "scan", "region_max", region_max, pair, pair_json, r);
  scan.region_min[0] = region_min[0], scan.region_min[1] = region_min[1];
  scan.region_max[0] = region_max[0], scan.region_max[1] = region_max[1];
  take(s, "scan", "adaptive", scan.adaptive, [](const json& j) { return j.get<bool>(); },
       [](bool v) { return json(v); }, r);
  take(s, "scan", "max_refine_depth", scan.max_refine_depth, [](const json& j) { return j.get<int>(); },
       [](int v) { return json(v); }, r);
  take(s, "scan", "gap_factor", scan.gap_factor, number, as_json, r);
  take(s, "scan", "outlier_distance", scan.outlier_distance, number, as_json, r);
  take(s, "scan", "curvature_spacing", scan.curvature_spacing, [](const json& j) { return j.get<bool>(); },
       [](bool v) { return json(v); }, r);
  take(s, "scan", "min_feature", scan.min_feature, number, as_json, r);
  if (plan.contains("probe")) {
    const json& p = plan.at("probe");
    auto& probe = config.probe;
    take(p, "probe", "approach", probe.approach, number, as_json, r);
    take(p, "probe", "search", probe.search, number, as_json, r);
    take(p, "probe", "retract", probe.retract, number, as_json, r);
    take(p, "probe", "touch_feed_mm_per_min", probe.touch_feed_mm_per_min, number, as_json, r);
  }
  return result;
}

}  // namespace lamina::daemon
