#pragma once
// The reconstruction part of a report as JSON: one form for
// `lamina-reconstruct --report` and for laminad's report.json and
// GET /api/v1/report, which add their own fields around it (the tool's
// input and timings; the scan's hits, refinements, probing).
//
//   {"levels": [{z, source_line, contours, points, outer_walls, holes, max_depth,
//                material_area_mm2, repairs (count), repair_details {duplicates,
//                collinear, spikes}, warnings}],
//    "slabs": [{index, lower_z, upper_z, transitions [{kind, lower_contours,
//               upper_contours, ambiguous, iou, joined?: {gap_mm}}], ambiguous, triangles,
//               warnings}],
//    "ambiguous_slabs": [{index, lower_z, upper_z}],
//    "finished", "implied_euler_characteristic", "points" (all levels),
//    "topology": {...} or null until the mesh is checked,
//    "mesh": {vertices, triangles, edges}, "vertices", "triangles",
//    "area_mm2", "volume_mm3"}                       (the last five with a check)
//
// A warning is {kind, z, message, action} plus suggested_z when the action
// is not "none".

#include <nlohmann/json_fwd.hpp>

#include "reconstruct/mesh_check.hpp"
#include "reconstruct/skin.hpp"

namespace lamina::reconstruct {

nlohmann::json warning_json(const Warning& warning);

/// `check` is the check of the skin's mesh, nullptr when it has not been
/// checked (a scan in progress): topology is then null and the mesh
/// figures are absent.
nlohmann::json skin_report_json(const SkinReport& report, const MeshCheck* check);

}  // namespace lamina::reconstruct
