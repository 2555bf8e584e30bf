// A plan posted to the API goes through the config's own [scan] reader
// (apply_plan): the same limits as the file, the same errors with the
// body's line, and the configured values for every field it leaves out.
#include <cmath>
#include <string>

#include <gtest/gtest.h>

#include "daemon/config.hpp"
#include "protocol/plan_validation.hpp"

namespace lamina::daemon {
namespace {

const Config& configured() {
  static const Config config = parse_config(
      "[machine]\nclearance_z = 150\n[scan]\nz_min = 2\nz_max = 80\nlevels = 40\nstrategy = \"radial\"\n"
      "point_spacing = 3\nregion_min = [50, 60]\nregion_max = [250, 240]\nadaptive = false\nmax_refine_depth = 2\n",
      "/etc/lamina/plan.toml");
  return config;
}

ScanConfig apply(const std::string& body) {
  auto parsed = protocol::parse_plan_request(body);
  if (auto* error = std::get_if<protocol::FieldError>(&parsed)) throw std::runtime_error(error->message);
  return apply_plan(configured(), std::get<protocol::PlanRequest>(parsed));
}

/// The error a body gets: option, line and a fragment of the message.
void expect_error(const std::string& body, const std::string& option, std::size_t line, const std::string& fragment,
                  bool beyond_machine = false) {
  try {
    (void)apply(body);
    ADD_FAILURE() << "accepted: " << body;
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.option(), option) << e.what();
    EXPECT_EQ(e.line(), line) << e.what();
    EXPECT_EQ(e.file(), k_plan_source) << e.what();
    EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
    EXPECT_EQ(e.beyond_machine(), beyond_machine) << e.what();
  }
}

TEST(ConfigPlan, AnEmptyPlanIsTheConfiguredOne) {
  const ScanConfig s = apply("{}");
  const ScanConfig& c = configured().scan;
  EXPECT_EQ(s.levels, c.levels);
  EXPECT_EQ(s.spacing, c.spacing);
  EXPECT_EQ(s.strategy, ScanStrategy::radial);
  EXPECT_DOUBLE_EQ(s.point_spacing, 3);
  EXPECT_DOUBLE_EQ(s.region_min[0], 50);
  EXPECT_DOUBLE_EQ(s.region_max[1], 240);
  EXPECT_FALSE(s.adaptive);
  EXPECT_EQ(s.max_refine_depth, 2);
}

TEST(ConfigPlan, EveryFieldOfTheScanTableIsRead) {
  const ScanConfig s = apply(R"({"normal": [0, 0, 2], "z_min": 5, "z_max": 60, "spacing": 2.5,
    "strategy": "contour-follow", "point_spacing": 1.5, "region_min": [10, 20], "region_max": [200, 210],
    "adaptive": true, "max_refine_depth": 4, "gap_factor": 5, "outlier_distance": 0.7, "curvature_spacing": true})");
  EXPECT_DOUBLE_EQ(s.normal.z, 1.0) << "normalised, as in the file";
  EXPECT_DOUBLE_EQ(s.z_min, 5);
  EXPECT_DOUBLE_EQ(s.z_max, 60);
  ASSERT_TRUE(s.spacing);
  EXPECT_DOUBLE_EQ(*s.spacing, 2.5);
  EXPECT_FALSE(s.levels) << "spacing replaces the configured levels";
  EXPECT_EQ(s.strategy, ScanStrategy::contour_follow);
  EXPECT_DOUBLE_EQ(s.point_spacing, 1.5);
  EXPECT_DOUBLE_EQ(s.region_min[0], 10);
  EXPECT_DOUBLE_EQ(s.region_min[1], 20);
  EXPECT_DOUBLE_EQ(s.region_max[0], 200);
  EXPECT_DOUBLE_EQ(s.region_max[1], 210);
  EXPECT_TRUE(s.adaptive);
  EXPECT_EQ(s.max_refine_depth, 4);
  EXPECT_DOUBLE_EQ(s.gap_factor, 5);
  EXPECT_DOUBLE_EQ(s.outlier_distance, 0.7);
  EXPECT_TRUE(s.curvature_spacing);
}

TEST(ConfigPlan, APostedNormalKeepsTheConfiguredRegionAsTheFileDoes) {
  // A `normal` line added to the file's [scan] keeps the file's region lines,
  // read in the plane of the new normal; a posted normal does the same.
  const ScanConfig s = apply(R"({"normal": [0, 0.05, 1]})");
  EXPECT_DOUBLE_EQ(s.region_min[0], 50);
  EXPECT_DOUBLE_EQ(s.region_min[1], 60);
  EXPECT_DOUBLE_EQ(s.region_max[0], 250);
  EXPECT_DOUBLE_EQ(s.region_max[1], 240);
  // A region posted with it replaces what it names.
  const ScanConfig r = apply(R"({"normal": [1, 0, 0], "z_min": 10, "z_max": 290, "region_max": [250, 190]})");
  EXPECT_DOUBLE_EQ(r.normal.x, 1.0);
  EXPECT_DOUBLE_EQ(r.region_min[0], 50);
  EXPECT_DOUBLE_EQ(r.region_min[1], 60);
  EXPECT_DOUBLE_EQ(r.region_max[0], 250);
  EXPECT_DOUBLE_EQ(r.region_max[1], 190);
  // A kept region the new normal's envelope does not hold says so.
  expect_error(R"({"normal": [1, 0, 0], "z_min": 10, "z_max": 290})", "scan.region_max", 1,
               "lies outside the envelope on v (envelope to 200)", true);
}

TEST(ConfigPlan, TheConfigsLimitsHold) {
  expect_error(R"({"levels": 1})", "scan.levels", 1, "must be in [2, 100000] (got 1)");
  expect_error("{\n  \"spacing\": 1e-6\n}", "scan.spacing", 2, "gives more than 100000 levels");
  expect_error(R"({"spacing": 1e-4})", "scan.spacing", 1, "gives more than 100000 levels");
  expect_error(R"({"max_refine_depth": 16})", "scan.max_refine_depth", 1, "must be in [0, 10] (got 16)");
  expect_error("{\"z_min\": 5,\n \"z_max\": 2}", "scan.z_max", 2, "must exceed z_min");
  expect_error(R"({"z_max": 160})", "scan.z_max", 1, "must be below machine.clearance_z", true);
  expect_error(R"({"z_max": 500})", "scan.z_max", 1, "lies outside the envelope", true);
  expect_error(R"({"region_max": [400, 100]})", "scan.region_max", 1, "lies outside the envelope", true);
  expect_error(R"({"levels": 10, "spacing": 2})", "scan.levels", 1, "not both");
  expect_error(R"({"normal": [0, 0, 0]})", "scan.normal", 1, "non-zero");
  expect_error(R"({"point_spacing": 0})", "scan.point_spacing", 1, "");
  expect_error(R"({"strategy": "trace"})", "scan.strategy", 1, "for arms");
  expect_error(R"({"spacing": 300})", "scan.spacing", 1, "larger than the range");
}

TEST(ConfigPlan, TypesAndNamesAreCheckedAsInTheFile) {
  expect_error("{\n\n \"spacnig\": 2}", "scan.spacnig", 3, "unknown option (did you mean 'spacing'?)");
  expect_error(R"({"strategy": "radail"})", "scan.strategy", 1, "(did you mean 'radial'?)");
  expect_error(R"({"z_max": "high"})", "scan.z_max", 1, "must be a number, not a string");
  expect_error(R"({"levels": 2.5})", "scan.levels", 1, "must be an integer, not a float");
  expect_error(R"({"adaptive": 1})", "scan.adaptive", 1, "must be true or false");
  expect_error(R"({"point_spacing": null})", "scan.point_spacing", 1, "must not be null");
  expect_error(R"({"region_min": [0]})", "scan.region_min", 1, "must be an array of 2 numbers");
  expect_error(R"({"normal": [0, "z", 1]})", "scan.normal", 1, "must be a number");
  expect_error(R"({"region_min": [0, null]})", "scan.region_min", 1, "must not hold null");
  expect_error(R"({"levels": 18446744073709551615})", "scan.levels", 1, "too large");
}

// A client's 1 MB name is refused as unknown with no suggestion: its
// "did you mean" skips names whose length alone rules them out, instead
// of building a table of a million rows per known name (21 s of CPU and
// 1.7 GB for one request under ASan, found by the hostile-client scenario).
TEST(ConfigPlan, AHugeUnknownNameIsRefusedWithoutASuggestion) {
  const std::string name = "spacing" + std::string(1 << 20, 'x');
  try {
    (void)apply("{\"" + name + "\": 2}");
    ADD_FAILURE() << "a 1 MB unknown name was accepted";
  } catch (const ConfigError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("unknown option"), std::string::npos) << what.substr(0, 200);
    EXPECT_EQ(what.find("did you mean"), std::string::npos) << what.substr(0, 200);
  }
}

}  // namespace
}  // namespace lamina::daemon
