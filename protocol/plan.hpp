#pragma once
// The scan plan as the API carries it: the fields of the config's [scan]
// table (DESIGN.md section 4.7), with the names the table gives them. The
// status shows the plan in force as one of these; a client may POST one
// (any subset of its fields) to /api/v1/scan.
//
// Validation is not here: a posted plan goes through the same reader as the
// config file's [scan] table (daemon/config.hpp, apply_plan), which knows the
// machine's envelope and names the line of a bad field.

#include <array>
#include <optional>
#include <string>

#include <nlohmann/json.hpp>

namespace lamina::protocol {

struct ScanPlan {
  std::array<double, 3> normal{0, 0, 1};  ///< unit sweep normal
  double z_min = 1.0;                     ///< mm, level coordinate along the normal
  double z_max = 80.0;
  std::optional<double> spacing;          ///< mm between levels; exactly one of spacing and levels is set
  std::optional<int> levels;
  std::string strategy = "contour-follow";  ///< contour-follow | radial | trace
  double point_spacing = 2.0;             ///< mm along a contour
  std::array<double, 2> region_min{0, 0};  ///< in-plane search area, mm (plane frame)
  std::array<double, 2> region_max{300, 300};
  bool adaptive = true;
  int max_refine_depth = 3;
  double gap_factor = 3.0;
  double outlier_distance = 0;            ///< mm; 0: 1.5 * point_spacing
  bool curvature_spacing = false;
};

/// Every field; the unset one of spacing and levels is left out, so the
/// JSON of a plan in force can be posted back as it is.
void to_json(nlohmann::json& out, const ScanPlan& plan);
/// Reads a complete plan (as the status shows it). Throws
/// nlohmann::json::exception on a missing or mistyped field.
void from_json(const nlohmann::json& in, ScanPlan& plan);

}  // namespace lamina::protocol
