#include "reconstruct/report_json.hpp"

#include <nlohmann/json.hpp>

namespace lamina::reconstruct {

using nlohmann::json;

json warning_json(const Warning& warning) {
  json out{{"kind", to_string(warning.kind)},
           {"z", warning.z},
           {"message", warning.message},
           {"action", to_string(warning.action)}};
  if (warning.action != SuggestedAction::kNone) out["suggested_z"] = warning.suggested_z;
  return out;
}

namespace {

json warnings_json(const std::vector<Warning>& warnings) {
  json out = json::array();
  for (const Warning& w : warnings) out.push_back(warning_json(w));
  return out;
}

json level_json(const LevelReport& level) {
  return {{"z", level.z},
          {"source_line", level.source_line},
          {"contours", level.contours},
          {"points", level.points},
          {"outer_walls", level.outer_walls},
          {"holes", level.holes},
          {"max_depth", level.max_depth},
          {"material_area_mm2", level.material_area_mm2},
          // The count is what laminad reported before the two reports
          // became one; the details are what lamina-reconstruct reported.
          {"repairs", level.repairs.total()},
          {"repair_details",
           {{"duplicates", level.repairs.duplicates},
            {"collinear", level.repairs.collinear},
            {"spikes", level.repairs.spikes}}},
          {"warnings", warnings_json(level.warnings)}};
}

json slab_json(std::size_t index, const SlabReport& slab) {
  json transitions = json::array();
  for (const Transition& t : slab.transitions) {
    json transition{{"kind", to_string(t.kind)},
                    {"lower_contours", t.lower_contours},
                    {"upper_contours", t.upper_contours},
                    {"ambiguous", t.ambiguous},
                    {"iou", t.iou}};
    if (t.joined) transition["joined"] = {{"gap_mm", t.join_gap_mm}};
    transitions.push_back(std::move(transition));
  }
  return {{"index", index},
          {"lower_z", slab.lower_z},
          {"upper_z", slab.upper_z},
          {"transitions", transitions},
          {"ambiguous", slab.ambiguous},
          {"triangles", slab.triangles},
          {"warnings", warnings_json(slab.warnings)}};
}

}  // namespace

json skin_report_json(const SkinReport& report, const MeshCheck* check) {
  json levels = json::array();
  std::size_t points = 0;
  for (const LevelReport& level : report.levels) {
    points += level.points;
    levels.push_back(level_json(level));
  }
  json slabs = json::array();
  json ambiguous = json::array();
  for (std::size_t i = 0; i < report.slabs.size(); ++i) {
    const SlabReport& slab = report.slabs[i];
    slabs.push_back(slab_json(i, slab));
    // Where to insert a level, without looking the slab up.
    if (slab.ambiguous) ambiguous.push_back({{"index", i}, {"lower_z", slab.lower_z}, {"upper_z", slab.upper_z}});
  }
  json out{{"levels", levels},
           {"slabs", slabs},
           {"ambiguous_slabs", ambiguous},
           {"finished", report.finished},
           {"implied_euler_characteristic", report.implied_euler_characteristic},
           {"points", points}};
  if (!check) {
    out["topology"] = nullptr;
    return out;
  }
  out["topology"] = {{"components", check->components},
                     {"genus", check->genus},
                     {"euler_characteristic", check->euler_characteristic},
                     {"implied_euler_characteristic", report.implied_euler_characteristic},
                     {"closed", check->closed},
                     {"manifold", check->manifold},
                     {"oriented", check->oriented},
                     {"outward", check->outward},
                     {"boundary_edges", check->boundary_edges},
                     {"boundary_loops", check->boundary_loops},
                     {"non_manifold_edges", check->non_manifold_edges},
                     {"non_manifold_vertices", check->non_manifold_vertices},
                     {"degenerate_triangles", check->degenerate_triangles},
                     {"self_intersections", check->self_intersections}};
  out["mesh"] = {{"vertices", check->vertices}, {"triangles", check->triangles}, {"edges", check->edges}};
  // Top-level copies: laminad's report had them there before.
  out["vertices"] = check->vertices;
  out["triangles"] = check->triangles;
  out["area_mm2"] = check->area;
  out["volume_mm3"] = check->volume;
  return out;
}

}  // namespace lamina::reconstruct
