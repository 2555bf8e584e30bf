// What an inspection writes: the colour map, the coloured PLY (read back by
// CGAL's reader and by hand), inspection.csv and the report section.
#include "reconstruct/inspection_output.hpp"

#include <gtest/gtest.h>

#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>

#include <nlohmann/json.hpp>

#include "reconstruct/mesh_io.hpp"
#include "tests/reconstruct/inspection_parts.hpp"

namespace lamina::reconstruct {
namespace {

TEST(DeviationColour, BlueAtTheLowerBoundGreyAtZeroRedAtTheUpperClampedBeyond) {
  const Tolerance t{-0.05, 0.1};
  using Rgb = std::array<std::uint8_t, 3>;
  EXPECT_EQ(deviation_colour(0, t), (Rgb{221, 221, 221}));
  EXPECT_EQ(deviation_colour(-0.05, t), (Rgb{59, 76, 192}));
  EXPECT_EQ(deviation_colour(-1, t), (Rgb{59, 76, 192}));
  EXPECT_EQ(deviation_colour(0.1, t), (Rgb{180, 4, 38}));
  EXPECT_EQ(deviation_colour(7, t), (Rgb{180, 4, 38}));
  // Each side scaled by its own bound: half the lower and half the upper are equally far from grey.
  const Rgb low = deviation_colour(-0.025, t), high = deviation_colour(0.05, t);
  EXPECT_EQ(low, (Rgb{141, 176, 254}));
  EXPECT_EQ(high, (Rgb{244, 154, 123}));
  // Below zero bluer than red, above redder than blue.
  for (int i = 1; i < 100; ++i) {
    const double d = -0.05 + 0.15 * i / 100;
    const Rgb c = deviation_colour(d, t);
    if (d < -1e-9) {
      EXPECT_LT(c[0], c[2]) << d;
    } else if (d > 1e-9) {
      EXPECT_GT(c[0], c[2]) << d;
    }
  }
  EXPECT_EQ(deviation_colour(std::nan(""), t), (Rgb{221, 221, 221}));
  // A band that does not hold zero: grey at its middle.
  EXPECT_EQ(deviation_colour(0.15, {0.1, 0.2}), (Rgb{221, 221, 221}));
}

TEST(DeviationPly, HasQualityAndColourPerVertexAndReadsBackAsTheSameMesh) {
  const TriangleMesh mesh = test::make_blob(1, 40, 2);
  std::vector<double> deviation;
  for (std::size_t i = 0; i < mesh.vertices.size(); ++i) deviation.push_back(0.3 * std::sin(static_cast<double>(i)));
  const Tolerance t{-0.1, 0.1};
  const std::string bytes = encode_deviation_ply(mesh, deviation, t);
  const std::size_t end = bytes.find("end_header\n");
  ASSERT_NE(end, std::string::npos);
  const std::string header = bytes.substr(0, end);
  for (const char* line : {"format binary_little_endian 1.0", "property float quality", "property uchar red",
                           "property uchar green", "property uchar blue", "property list uchar int vertex_indices"})
    EXPECT_NE(header.find(line), std::string::npos) << line;
  EXPECT_NE(header.find("element vertex " + std::to_string(mesh.vertices.size())), std::string::npos);
  // Vertex records by hand: x y z quality r g b.
  const char* body = bytes.data() + end + std::strlen("end_header\n");
  for (std::size_t i : {std::size_t{0}, std::size_t{5}, mesh.vertices.size() - 1}) {
    float q = 0;
    std::memcpy(&q, body + 19 * i + 12, 4);
    EXPECT_FLOAT_EQ(q, static_cast<float>(deviation[i]));
    const auto rgb = deviation_colour(deviation[i], t);
    EXPECT_EQ(static_cast<std::uint8_t>(body[19 * i + 16]), rgb[0]);
    EXPECT_EQ(static_cast<std::uint8_t>(body[19 * i + 18]), rgb[2]);
  }
  EXPECT_EQ(bytes.size(), end + std::strlen("end_header\n") + 19 * mesh.vertices.size() + 13 * mesh.triangles.size());
  // And an ordinary PLY reader takes it (CGAL's, through ours).
  const auto path = std::filesystem::temp_directory_path() / "lamina_deviation_test.ply";
  {
    std::ofstream out(path, std::ios::binary);
    out << bytes;
  }
  const TriangleMesh back = read_mesh_file(path);
  std::filesystem::remove(path);
  ASSERT_EQ(back.vertices.size(), mesh.vertices.size());
  ASSERT_EQ(back.triangles.size(), mesh.triangles.size());
  EXPECT_NEAR(back.vertices[7].x, mesh.vertices[7].x, 1e-5);
  EXPECT_THROW(encode_deviation_ply(mesh, {0.1}, t), std::invalid_argument);
}

Inspection small_inspection() {
  Inspection i;
  i.alignment = Alignment::best_fit;
  i.transform = RigidTransform::translation({1, 2, 3});
  i.fit.rms_mm = 0.004;
  i.fit.iterations = 7;
  i.fit.converged = true;
  i.tolerance = {-0.05, 0.05};
  i.levels.push_back({1.0, deviation_stats({0.01, -0.02}, i.tolerance), {{{1, 2, 1}, 0.01}, {{2, 1, 1}, -0.02}}});
  i.levels.push_back({3.0, deviation_stats({0.07}, i.tolerance), {{{1, 1, 3}, 0.07}}});
  i.other = {{{0, 0, 9}, 0.0}};
  i.overall = deviation_stats({0.01, -0.02, 0.07, 0.0}, i.tolerance);
  i.coverage.radius_mm = 1.5;
  i.coverage.not_measured_area_mm2 = 42;
  i.coverage.regions.push_back({42, {1, 1, 10}, {0, 0, 1}, {}});
  return i;
}

TEST(InspectionCsv, OneRowPerPointWithItsLevel) {
  const std::string csv = inspection_csv(small_inspection());
  std::istringstream in(csv);
  std::string line;
  std::getline(in, line);
  EXPECT_EQ(line, "level,x,y,z,deviation_mm");
  std::vector<std::string> rows;
  while (std::getline(in, line)) rows.push_back(line);
  ASSERT_EQ(rows.size(), 4u);
  EXPECT_EQ(rows[0], "0,1.0000,2.0000,1.0000,0.01000");
  EXPECT_EQ(rows[2], "1,1.0000,1.0000,3.0000,0.07000");
  EXPECT_EQ(rows[3], "-1,0.0000,0.0000,9.0000,0.00000");
}

TEST(InspectionJson, HasEveryFieldTheDesignNames) {
  const nlohmann::json j = inspection_json(small_inspection(), "part.stl");
  for (const char* key : {"nominal", "alignment", "transform", "fit_rms_mm", "iterations", "deviation", "tolerance",
                          "within_tolerance", "levels", "not_measured_area_mm2"})
    EXPECT_TRUE(j.contains(key)) << key;
  EXPECT_EQ(j["nominal"], "part.stl");
  EXPECT_EQ(j["alignment"], "best-fit");
  ASSERT_EQ(j["transform"].size(), 4u);
  EXPECT_EQ(j["transform"][0], nlohmann::json({1.0, 0.0, 0.0, 1.0}));
  EXPECT_EQ(j["transform"][2][3], 3.0);
  EXPECT_EQ(j["transform"][3], nlohmann::json({0.0, 0.0, 0.0, 1.0}));
  for (const char* key : {"min", "max", "mean", "sigma", "rms"}) EXPECT_TRUE(j["deviation"].contains(key)) << key;
  EXPECT_DOUBLE_EQ(j["deviation"]["max"], 0.07);
  EXPECT_EQ(j["tolerance"], nlohmann::json({-0.05, 0.05}));
  EXPECT_DOUBLE_EQ(j["within_tolerance"], 0.75);
  ASSERT_EQ(j["levels"].size(), 2u);
  for (const char* key : {"z", "min", "max", "mean"}) EXPECT_TRUE(j["levels"][0].contains(key)) << key;
  EXPECT_DOUBLE_EQ(j["levels"][0]["min"], -0.02);
  EXPECT_DOUBLE_EQ(j["not_measured_area_mm2"], 42);
  EXPECT_EQ(j["iterations"], 7);
  EXPECT_EQ(j["in_tolerance"], false);
  EXPECT_EQ(j["not_measured"][0]["centroid"], nlohmann::json({1.0, 1.0, 10.0}));
}

}  // namespace
}  // namespace lamina::reconstruct
