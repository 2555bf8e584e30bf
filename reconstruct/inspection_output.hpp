#pragma once
// What an inspection writes (DESIGN.md section 4.9): the report's
// `inspection` section, inspection.csv, and the mesh coloured by deviation
// (binary PLY with per-vertex `float quality` and `uchar red, green, blue`,
// which MeshLab shows as quality and colour).

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include <nlohmann/json_fwd.hpp>

#include "reconstruct/inspect.hpp"
#include "reconstruct/mesh.hpp"

namespace lamina::reconstruct {

/// The colour of a deviation: a diverging map (Moreland's cool to warm) from
/// blue at the lower tolerance through grey at 0 to red at the upper one,
/// clamped beyond. With a band that does not contain 0, its middle is grey.
std::array<std::uint8_t, 3> deviation_colour(double deviation_mm, const Tolerance& tolerance) noexcept;

/// The mesh as binary PLY with each vertex's deviation as `quality` and its
/// colour. Throws std::invalid_argument unless there is one deviation per vertex.
std::string encode_deviation_ply(const TriangleMesh& mesh, const std::vector<double>& deviation_mm,
                                 const Tolerance& tolerance);

/// inspection.csv: header `level,x,y,z,deviation_mm`, one row per point:
/// its level's index (in z order; -1 for a point on no level), the surface
/// point in scan coordinates, its deviation.
std::string inspection_csv(const Inspection& inspection);

/// The report's `inspection` section. The fixed fields (DESIGN.md 4.9) plus
/// points, in_tolerance, the fit's details, the coverage radius and the
/// not-measured regions (the largest `max_regions`), warnings.
nlohmann::json inspection_json(const Inspection& inspection, const std::string& nominal_path,
                               std::size_t max_regions = 50);

}  // namespace lamina::reconstruct
