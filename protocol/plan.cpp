#include "protocol/plan.hpp"

namespace lamina::protocol {

using nlohmann::json;

void to_json(json& out, const ScanPlan& plan) {
  out = json{{"normal", plan.normal},
             {"z_min", plan.z_min},
             {"z_max", plan.z_max},
             {"strategy", plan.strategy},
             {"point_spacing", plan.point_spacing},
             {"region_min", plan.region_min},
             {"region_max", plan.region_max},
             {"adaptive", plan.adaptive},
             {"max_refine_depth", plan.max_refine_depth},
             {"gap_factor", plan.gap_factor},
             {"outlier_distance", plan.outlier_distance},
             {"curvature_spacing", plan.curvature_spacing}};
  if (plan.spacing) out["spacing"] = *plan.spacing;
  if (plan.levels) out["levels"] = *plan.levels;
}

void from_json(const json& in, ScanPlan& plan) {
  ScanPlan p;
  in.at("normal").get_to(p.normal);
  in.at("z_min").get_to(p.z_min);
  in.at("z_max").get_to(p.z_max);
  if (in.contains("spacing") && !in.at("spacing").is_null()) p.spacing = in.at("spacing").get<double>();
  if (in.contains("levels") && !in.at("levels").is_null()) p.levels = in.at("levels").get<int>();
  in.at("strategy").get_to(p.strategy);
  in.at("point_spacing").get_to(p.point_spacing);
  in.at("region_min").get_to(p.region_min);
  in.at("region_max").get_to(p.region_max);
  in.at("adaptive").get_to(p.adaptive);
  in.at("max_refine_depth").get_to(p.max_refine_depth);
  p.gap_factor = in.value("gap_factor", p.gap_factor);
  p.outlier_distance = in.value("outlier_distance", p.outlier_distance);
  p.curvature_spacing = in.value("curvature_spacing", p.curvature_spacing);
  plan = std::move(p);
}

}  // namespace lamina::protocol
