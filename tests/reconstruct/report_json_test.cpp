#include "reconstruct/report_json.hpp"

#include <cstddef>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "reconstruct/mesh_check.hpp"
#include "reconstruct/skin.hpp"
#include "tests/reconstruct/level_helpers.hpp"

namespace lamina::reconstruct {
namespace {

using test::raw_level;
using test::rectangle;

// A skin with a repaired level, a simple slab and an ambiguous one: two
// bars at z = 2, two crossing bars at z = 4 (2:2, all crossing).
Skin skin_with_an_ambiguous_slab() {
  Skin skin;
  // Bar one has a repeated point and a collinear one: three repairs.
  std::vector<Point2> bar = rectangle(-5, -10, -3, 10);
  bar.insert(bar.begin() + 1, {-4, -10});
  bar.insert(bar.begin() + 1, bar[0]);
  EXPECT_TRUE(skin.add_level(raw_level(0, {bar, rectangle(3, -10, 5, 10)})).ok());
  EXPECT_TRUE(skin.add_level(raw_level(2, {rectangle(-5, -10, -3, 10), rectangle(3, -10, 5, 10)})).ok());
  EXPECT_TRUE(skin.add_level(raw_level(4, {rectangle(-10, -6, 10, -4), rectangle(-10, 4, 10, 6)})).ok());
  return skin;
}

TEST(ReportJson, RepairsAreACountWithTheirDetailsBeside) {
  Skin skin = skin_with_an_ambiguous_slab();
  const SkinReport report = skin.report();
  const nlohmann::json j = skin_report_json(report, nullptr);
  ASSERT_EQ(j["levels"].size(), 3u);
  const ContourRepairs& repairs = report.levels[0].repairs;
  ASSERT_GT(repairs.total(), 0u);
  const nlohmann::json& level = j["levels"][0];
  ASSERT_TRUE(level["repairs"].is_number_unsigned());
  EXPECT_EQ(level["repairs"].get<std::size_t>(), repairs.total());
  EXPECT_EQ(level["repair_details"]["duplicates"].get<std::size_t>(), repairs.duplicates);
  EXPECT_EQ(level["repair_details"]["collinear"].get<std::size_t>(), repairs.collinear);
  EXPECT_EQ(level["repair_details"]["spikes"].get<std::size_t>(), repairs.spikes);
  EXPECT_EQ(j["levels"][1]["repairs"].get<std::size_t>(), 0u);
  // The repair is also a warning, which says it needs no action.
  ASSERT_FALSE(level["warnings"].empty());
  EXPECT_EQ(level["warnings"][0]["kind"], "repair");
  EXPECT_EQ(level["warnings"][0]["action"], "none");
  EXPECT_FALSE(level["warnings"][0].contains("suggested_z"));
  EXPECT_EQ(j["points"].get<std::size_t>(), report.levels[0].points + report.levels[1].points + report.levels[2].points);
}

TEST(ReportJson, AmbiguousSlabsNameTheirIndexAndLevels) {
  Skin skin = skin_with_an_ambiguous_slab();
  const nlohmann::json j = skin_report_json(skin.report(), nullptr);
  ASSERT_EQ(j["slabs"].size(), 2u);
  EXPECT_FALSE(j["slabs"][0]["ambiguous"].get<bool>());
  EXPECT_TRUE(j["slabs"][1]["ambiguous"].get<bool>());
  ASSERT_EQ(j["ambiguous_slabs"].size(), 1u);
  const nlohmann::json& entry = j["ambiguous_slabs"][0];
  EXPECT_EQ(entry["index"].get<std::size_t>(), 1u);
  EXPECT_EQ(entry["lower_z"].get<double>(), 2.0);
  EXPECT_EQ(entry["upper_z"].get<double>(), 4.0);
  EXPECT_EQ(j["slabs"][1]["index"].get<std::size_t>(), 1u);
  EXPECT_EQ(j["slabs"][1]["transitions"][0]["kind"], "n:m");
  // Its warning asks for a level in between.
  bool asks = false;
  for (const auto& w : j["slabs"][1]["warnings"])
    asks = asks || (w["action"] == "insert-level" && w["suggested_z"].get<double>() == 3.0);
  EXPECT_TRUE(asks) << j["slabs"][1]["warnings"].dump();
}

TEST(ReportJson, TopologyIsNullUntilTheMeshIsChecked) {
  Skin skin = skin_with_an_ambiguous_slab();
  const nlohmann::json partial = skin_report_json(skin.report(), nullptr);
  EXPECT_TRUE(partial["topology"].is_null());
  EXPECT_FALSE(partial.contains("mesh"));
  EXPECT_FALSE(partial["finished"].get<bool>());

  ASSERT_TRUE(skin.finish().ok());
  const MeshCheck check = check_mesh(skin.mesh());
  const SkinReport report = skin.report();
  const nlohmann::json j = skin_report_json(report, &check);
  EXPECT_TRUE(j["finished"].get<bool>());
  const nlohmann::json& t = j["topology"];
  EXPECT_EQ(t["genus"].get<long>(), check.genus);
  EXPECT_EQ(t["components"].get<std::size_t>(), check.components);
  EXPECT_EQ(t["closed"].get<bool>(), check.closed);
  EXPECT_EQ(t["boundary_loops"].get<std::size_t>(), check.boundary_loops);
  EXPECT_EQ(t["implied_euler_characteristic"].get<long>(), report.implied_euler_characteristic);
  EXPECT_EQ(j["implied_euler_characteristic"].get<long>(), report.implied_euler_characteristic);
  EXPECT_EQ(j["mesh"]["triangles"].get<std::size_t>(), check.triangles);
  EXPECT_EQ(j["triangles"].get<std::size_t>(), check.triangles);
  EXPECT_EQ(j["vertices"].get<std::size_t>(), check.vertices);
  EXPECT_DOUBLE_EQ(j["volume_mm3"].get<double>(), check.volume);
}

}  // namespace
}  // namespace lamina::reconstruct
