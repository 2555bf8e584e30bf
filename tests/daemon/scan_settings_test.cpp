#include "daemon/scan_settings.hpp"

#include <gtest/gtest.h>

namespace lamina::daemon {
namespace {

Config config(const std::string& scan_extra = "", const std::string& probe = "stylus_radius = 1.0\n",
              const std::string& levels = "spacing = 4\n") {
  return parse_config("[probe]\n" + probe + "[scan]\nz_min = 2\nz_max = 38\n" + levels + scan_extra,
                      "/tmp/lamina.toml");
}

TEST(ScanSettings, TheSameConfigRestoresNothing) {
  Config c = config();
  const auto text = scan_settings(c).dump();
  const auto restore = restore_scan_settings(text, c);
  EXPECT_TRUE(restore.resumable);
  EXPECT_TRUE(restore.restored.empty()) << ::testing::PrintToString(restore.restored);
}

TEST(ScanSettings, AScanResumesWithTheSettingsItBeganWith) {
  const Config began = config("point_spacing = 1.5\nstrategy = \"radial\"\nregion_min = [110, 120]\n",
                              "stylus_radius = 1.0\napproach = 3\n");
  Config now = config("", "stylus_radius = 1.0\n", "levels = 5\n");  // a count, everything else default
  const auto restore = restore_scan_settings(scan_settings(began).dump(), now);
  ASSERT_TRUE(restore.resumable);
  EXPECT_EQ(now.scan.point_spacing, 1.5);
  EXPECT_EQ(now.scan.strategy, ScanStrategy::radial);
  EXPECT_EQ(now.scan.region_min[1], 120);
  ASSERT_TRUE(now.scan.spacing);
  EXPECT_EQ(*now.scan.spacing, 4);
  EXPECT_FALSE(now.scan.levels);
  EXPECT_EQ(now.probe.approach, 3);
  // Each difference is said, with both values.
  bool said = false;
  for (const auto& r : restore.restored) said = said || r == "scan.point_spacing = 1.5 (the config now says 2)";
  EXPECT_TRUE(said) << ::testing::PrintToString(restore.restored);
  EXPECT_EQ(restore.restored.size(), 6u) << ::testing::PrintToString(restore.restored);
}

TEST(ScanSettings, AnotherStylusOrMachineKindCannotResume) {
  const Config began = config();
  Config now = config("", "stylus_radius = 1.5\n");
  const auto restore = restore_scan_settings(scan_settings(began).dump(), now);
  EXPECT_FALSE(restore.resumable);
  ASSERT_EQ(restore.refused.size(), 1u);
  EXPECT_EQ(restore.refused[0], "probe.stylus_radius was 1, is now 1.5");
  EXPECT_EQ(now.probe.stylus_radius, 1.5);  // nothing taken
}

TEST(ScanSettings, AJournalFromBeforeTheSettingsResumesAsItIs) {
  Config now = config("point_spacing = 2.5\n");
  const auto restore = restore_scan_settings(R"({"z_max":38.0,"z_min":2.0})", now);
  EXPECT_TRUE(restore.resumable);
  EXPECT_TRUE(restore.restored.empty());
  EXPECT_EQ(now.scan.point_spacing, 2.5);
}

TEST(ScanSettings, MalformedSettingsThrow) {
  Config now = config();
  EXPECT_ANY_THROW(restore_scan_settings("{", now));
  EXPECT_ANY_THROW(restore_scan_settings(R"({"scan":{"strategy":"zigzag"}})", now));
  EXPECT_ANY_THROW(restore_scan_settings(R"({"scan":{"point_spacing":"wide"}})", now));
}

}  // namespace
}  // namespace lamina::daemon
