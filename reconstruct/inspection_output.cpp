#include "reconstruct/inspection_output.hpp"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <numbers>
#include <stdexcept>

#include <nlohmann/json.hpp>

namespace lamina::reconstruct {

namespace {

static_assert(std::endian::native == std::endian::little, "the PLY writer assumes a little-endian host");

/// Moreland's cool-to-warm map ("Diverging Color Maps for Scientific
/// Visualization", 2009), sRGB, every eighth of its 33-entry table.
constexpr std::uint8_t k_cool_warm[9][3] = {{59, 76, 192},   {98, 130, 234},  {141, 176, 254},
                                            {184, 208, 249}, {221, 221, 221}, {245, 196, 173},
                                            {244, 154, 123}, {222, 96, 77},   {180, 4, 38}};

nlohmann::json point_json(const Point3& p) { return nlohmann::json::array({p.x, p.y, p.z}); }

}  // namespace

std::array<std::uint8_t, 3> deviation_colour(double deviation, const Tolerance& tolerance) noexcept {
  // t in [0, 1]: 0 at the lower bound, 0.5 at zero, 1 at the upper bound.
  double t = 0.5;
  if (std::isnan(deviation)) {
    t = 0.5;
  } else if (tolerance.lower < 0 && tolerance.upper > 0) {
    t = deviation < 0 ? 0.5 - 0.5 * std::min(deviation / tolerance.lower, 1.0)
                      : 0.5 + 0.5 * std::min(deviation / tolerance.upper, 1.0);
  } else if (tolerance.upper > tolerance.lower) {
    t = (deviation - tolerance.lower) / (tolerance.upper - tolerance.lower);
  }
  t = std::clamp(t, 0.0, 1.0);
  const double x = t * 8;
  const int i = std::min(static_cast<int>(x), 7);
  const double f = x - i;
  std::array<std::uint8_t, 3> rgb{};
  for (int k = 0; k < 3; ++k)
    rgb[static_cast<std::size_t>(k)] =
        static_cast<std::uint8_t>(std::lround((1 - f) * k_cool_warm[i][k] + f * k_cool_warm[i + 1][k]));
  return rgb;
}

std::string encode_deviation_ply(const TriangleMesh& mesh, const std::vector<double>& deviation,
                                 const Tolerance& tolerance) {
  if (deviation.size() != mesh.vertices.size())
    throw std::invalid_argument("coloured PLY: " + std::to_string(deviation.size()) + " deviations for " +
                                std::to_string(mesh.vertices.size()) + " vertices");
  for (const auto& t : mesh.triangles)
    for (std::uint32_t i : t)
      if (i >= mesh.vertices.size()) throw std::invalid_argument("coloured PLY: a triangle refers to a missing vertex");
  char tolerance_text[160];
  std::snprintf(tolerance_text, sizeof tolerance_text, "comment quality: deviation from the nominal, mm; colour clamped at [%g, %g]\n",
                tolerance.lower, tolerance.upper);
  std::string out = "ply\nformat binary_little_endian 1.0\ncomment lamina inspection, mm\n" + std::string(tolerance_text) +
                    "element vertex " + std::to_string(mesh.vertices.size()) +
                    "\nproperty float x\nproperty float y\nproperty float z\nproperty float quality\n"
                    "property uchar red\nproperty uchar green\nproperty uchar blue\nelement face " +
                    std::to_string(mesh.triangles.size()) + "\nproperty list uchar int vertex_indices\nend_header\n";
  const std::size_t header = out.size();
  out.resize(header + 19 * mesh.vertices.size() + 13 * mesh.triangles.size());
  char* at = out.data() + header;
  const auto put = [&at](auto value) {
    std::memcpy(at, &value, sizeof value);
    at += sizeof value;
  };
  for (std::size_t i = 0; i < mesh.vertices.size(); ++i) {
    const auto& v = mesh.vertices[i];
    put(static_cast<float>(v.x));
    put(static_cast<float>(v.y));
    put(static_cast<float>(v.z));
    put(static_cast<float>(deviation[i]));
    for (std::uint8_t c : deviation_colour(deviation[i], tolerance)) put(c);
  }
  for (const auto& t : mesh.triangles) {
    put(std::uint8_t{3});
    for (std::uint32_t i : t) put(static_cast<std::int32_t>(i));
  }
  return out;
}

std::string inspection_csv(const Inspection& inspection) {
  std::string out = "level,x,y,z,deviation_mm\n";
  char row[160];
  auto rows = [&](long level, const std::vector<PointDeviation>& points) {
    for (const auto& p : points) {
      const int n = std::snprintf(row, sizeof row, "%ld,%.4f,%.4f,%.4f,%.5f\n", level, p.surface.x, p.surface.y,
                                  p.surface.z, p.deviation);
      out.append(row, static_cast<std::size_t>(std::max(n, 0)));
    }
  };
  for (std::size_t i = 0; i < inspection.levels.size(); ++i) rows(static_cast<long>(i), inspection.levels[i].points);
  rows(-1, inspection.other);
  return out;
}

nlohmann::json inspection_json(const Inspection& inspection, const std::string& nominal_path, std::size_t max_regions) {
  using nlohmann::json;
  const RigidTransform& t = inspection.transform;
  json transform = json::array();
  for (int i = 0; i < 4; ++i)
    transform.push_back({t.m[static_cast<std::size_t>(4 * i)], t.m[static_cast<std::size_t>(4 * i + 1)],
                         t.m[static_cast<std::size_t>(4 * i + 2)], t.m[static_cast<std::size_t>(4 * i + 3)]});
  const DeviationStats& all = inspection.overall;
  json levels = json::array();
  for (const auto& level : inspection.levels) {
    const DeviationStats& s = level.stats;
    levels.push_back({{"z", level.z},
                      {"min", s.min},
                      {"max", s.max},
                      {"mean", s.mean},
                      {"sigma", s.sigma},
                      {"rms", s.rms},
                      {"within_tolerance", s.within_tolerance},
                      {"points", s.count}});
  }
  json regions = json::array();
  for (std::size_t i = 0; i < inspection.coverage.regions.size() && i < max_regions; ++i) {
    const auto& r = inspection.coverage.regions[i];
    regions.push_back({{"area_mm2", r.area_mm2},
                       {"centroid", point_json(r.centroid)},
                       {"normal", point_json(r.normal)},
                       {"box_min", point_json(r.box.min)},
                       {"box_max", point_json(r.box.max)}});
  }
  const FitResult& fit = inspection.fit;
  json j{{"nominal", nominal_path},
         {"alignment", std::string(to_string(inspection.alignment))},
         {"transform", transform},
         {"fit_rms_mm", fit.rms_mm},
         {"iterations", fit.iterations},
         {"deviation", {{"min", all.min}, {"max", all.max}, {"mean", all.mean}, {"sigma", all.sigma}, {"rms", all.rms}}},
         {"tolerance", {inspection.tolerance.lower, inspection.tolerance.upper}},
         {"within_tolerance", all.within_tolerance},
         {"levels", levels},
         {"not_measured_area_mm2", inspection.coverage.not_measured_area_mm2},
         // Beside the fixed fields:
         {"points", all.count},
         {"in_tolerance", all.count > 0 && all.within_tolerance == 1.0},
         {"coverage_radius_mm", inspection.coverage.radius_mm},
         {"nominal_area_mm2", inspection.coverage.nominal_area_mm2},
         {"not_measured_regions", inspection.coverage.regions.size()},
         {"not_measured", regions},
         {"warnings", inspection.warnings}};
  if (inspection.alignment == Alignment::best_fit) {
    j["fit"] = {{"start", std::string(to_string(fit.start))},
                {"converged", fit.converged},
                {"inliers", fit.inliers},
                {"inlier_rms_mm", fit.inlier_rms_mm},
                {"constrained_directions", fit.constrained},
                {"rotation_deg", t.rotation_angle() * 180 / std::numbers::pi},
                {"translation_mm", point_json(t.offset())}};
  }
  return j;
}

}  // namespace lamina::reconstruct
