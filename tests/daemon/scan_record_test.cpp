#include "daemon/scan_record.hpp"

#include <cmath>
#include <memory>
#include <numbers>
#include <vector>

#include <gtest/gtest.h>

#include "reconstruct/level.hpp"
#include "reconstruct/mesh_io.hpp"
#include "reconstruct/report_json.hpp"
#include "reconstruct/skin.hpp"

namespace lamina::daemon {
namespace {

using nlohmann::json;

std::vector<reconstruct::Point2> circle(double r, int n, double cx = 100, double cy = 100) {
  std::vector<reconstruct::Point2> p;
  for (int i = 0; i < n; ++i) {
    const double a = 2 * std::numbers::pi * i / n;
    p.push_back({cx + r * std::cos(a), cy + r * std::sin(a)});
  }
  return p;
}

/// A tube wall with a bore: outer radius varying with z, a hole of radius 5.
reconstruct::RawLevel tube_level(double z) {
  reconstruct::RawLevel level;
  level.z = z;
  level.contours.push_back({circle(20 + 2 * std::sin(z / 5), 60), 0});
  level.contours.push_back({circle(5, 24), 0});
  return level;
}

struct Published {
  std::shared_ptr<protocol::EventHub> hub = std::make_shared<protocol::EventHub>();
  ScanRecord record{hub};
  reconstruct::Skin skin;

  void add(double z) {
    const auto level = tube_level(z);
    ASSERT_TRUE(skin.add_level(level).ok()) << "z=" << z;
    record.level_done(level, skin, false, 100);
  }
};

// The record keeps the skin's report level by level (only the level and the
// slabs it changed): it must stay the report the skin itself gives, also when
// a level lands below the others or between two of them (refinement).
TEST(ScanRecord, ReportFollowsTheSkinLevelByLevelIncludingInsertedLevels) {
  Published p;
  p.record.begin_scan("scan", 4, protocol::ScanPlan{});
  for (double z : {10.0, 14.0, 18.0, 6.0, 12.0, 22.0, 16.0}) {
    p.add(z);
    const json expected = reconstruct::skin_report_json(p.skin.report(), nullptr);
    const json got = p.record.report();
    for (const char* key : {"levels", "slabs", "ambiguous_slabs", "finished", "implied_euler_characteristic"})
      EXPECT_EQ(got.at(key), expected.at(key)) << key << " after z=" << z;
  }
  ASSERT_TRUE(p.skin.finish().ok());
  p.record.skin_finished(p.skin);
  const json got = p.record.report();
  EXPECT_EQ(got.at("slabs"), reconstruct::skin_report_json(p.skin.report(), nullptr).at("slabs"));
  EXPECT_TRUE(got.at("finished").get<bool>());
  EXPECT_TRUE(got.at("topology").at("closed").get<bool>());
  EXPECT_EQ(got.at("topology").at("genus").get<int>(), 1);  // a tube with a bore, capped
}

// A level the skin refused is in the report, so a mesh that lacks it never
// passes for a whole one; a new scan starts without it.
TEST(ScanRecord, ARefusedLevelIsReportedAndWarnedAbout) {
  Published p;
  p.record.begin_scan("scan", 3, protocol::ScanPlan{});
  p.add(10.0);
  p.record.level_refused(12.5, "refused by the skin: contour 0: edges 4 and 28 cross");
  p.add(14.0);
  const json refused = p.record.report().at("refused_levels");
  ASSERT_EQ(refused.size(), 1u);
  EXPECT_DOUBLE_EQ(refused[0].at("z").get<double>(), 12.5);
  EXPECT_NE(refused[0].at("reason").get<std::string>().find("edges 4 and 28 cross"), std::string::npos);
  const auto warnings = p.record.status().warnings;
  ASSERT_FALSE(warnings.empty());
  EXPECT_NE(warnings.back().find("level z=12.5000: refused by the skin"), std::string::npos) << warnings.back();
  EXPECT_EQ(p.record.report().at("levels").size(), 2u);
  p.record.begin_scan("next", 3, protocol::ScanPlan{});
  EXPECT_TRUE(p.record.report().at("refused_levels").empty());
}

// Each level is a new revision whose mesh is the skin's at that moment; bytes
// a reader already has stay valid when the next revision lands.
TEST(ScanRecord, EachRevisionServesTheSkinsMeshOfThatMoment) {
  Published p;
  p.record.begin_scan("scan", 3, protocol::ScanPlan{});
  EXPECT_EQ(p.record.mesh(), nullptr);
  EXPECT_FALSE(p.record.encoded_mesh(protocol::MeshFormat::ply));
  p.add(10);
  p.add(14);
  const auto first = p.record.encoded_mesh(protocol::MeshFormat::ply);
  ASSERT_TRUE(first);
  const std::string first_bytes = *first.value().bytes;
  EXPECT_EQ(first_bytes, reconstruct::encode_mesh(p.skin.mesh(), reconstruct::MeshFormat::ply));
  EXPECT_EQ(first.value().revision, p.record.mesh_revision());
  // Asked again: the same encoding, not a new one.
  EXPECT_EQ(p.record.encoded_mesh(protocol::MeshFormat::ply).value().bytes, first.value().bytes);

  p.add(18);
  EXPECT_EQ(*first.value().bytes, first_bytes);
  const auto second = p.record.encoded_mesh(protocol::MeshFormat::ply);
  ASSERT_TRUE(second);
  EXPECT_EQ(second.value().revision, first.value().revision + 1);
  EXPECT_EQ(*second.value().bytes, reconstruct::encode_mesh(p.skin.mesh(), reconstruct::MeshFormat::ply));
  const auto off = p.record.encoded_mesh(protocol::MeshFormat::off);
  ASSERT_TRUE(off);
  EXPECT_EQ(*off.value().bytes, reconstruct::encode_mesh(p.skin.mesh(), reconstruct::MeshFormat::off));
  const auto mesh = p.record.mesh();
  ASSERT_NE(mesh, nullptr);
  EXPECT_EQ(mesh->triangles, p.skin.mesh().triangles);
}

// GET /levels/{i}: the skin's cleaned, oriented contours with the forest.
TEST(ScanRecord, LevelShowsTheCleanedContoursWithTheirForest) {
  Published p;
  p.record.begin_scan("scan", 2, protocol::ScanPlan{});
  p.add(10);
  p.add(14);
  const auto level = p.record.level(1);
  ASSERT_TRUE(level);
  const json& j = level.value();
  EXPECT_EQ(j.at("z").get<double>(), 14);
  const auto* prepared = p.skin.level(14);
  ASSERT_NE(prepared, nullptr);
  const json& contours = j.at("contours");
  ASSERT_EQ(contours.size(), prepared->contours.size());
  int holes = 0;
  for (std::size_t i = 0; i < contours.size(); ++i) {
    const auto& c = contours[i];
    ASSERT_EQ(c.at("points").size(), prepared->contours[i].points.size());
    EXPECT_EQ(c.at("points")[0][0].get<double>(), prepared->contours[i].points[0].x);
    EXPECT_EQ(c.at("points")[0][1].get<double>(), prepared->contours[i].points[0].y);
    EXPECT_EQ(c.at("depth").get<int>(), prepared->forest.nodes[i].depth);
    if (c.at("wall") == "hole") {
      ++holes;
      EXPECT_GE(c.at("parent").get<int>(), 0);
    }
  }
  EXPECT_EQ(holes, 1);
  EXPECT_TRUE(p.record.level(0).value().at("transition_above").is_object());
  EXPECT_TRUE(j.at("transition_above").is_null());  // the top level has no slab above yet
  EXPECT_FALSE(p.record.level(2));
}

}  // namespace
}  // namespace lamina::daemon
