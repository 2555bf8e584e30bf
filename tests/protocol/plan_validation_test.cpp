#include "protocol/plan_validation.hpp"

#include <gtest/gtest.h>

namespace lamina::protocol {
namespace {

using nlohmann::json;

std::string failing_field(const json& plan) {
  const auto error = validate_plan(plan);
  return error ? error->field : std::string("(accepted)");
}

TEST(PlanValidation, AcceptsAFullPlanAndAnEmptyOne) {
  EXPECT_EQ(failing_field(json::object()), "(accepted)");
  EXPECT_EQ(failing_field(json{{"normal", {0, 0, 1}}, {"z_min", 1.0}, {"z_max", 80}, {"spacing", 2.0},
                               {"strategy", "contour-follow"}, {"point_spacing", 2.0}, {"region_min", {0, 0}},
                               {"region_max", {300, 300}}, {"adaptive", true}, {"max_refine_depth", 3}}),
            "(accepted)");
  EXPECT_EQ(failing_field(json{{"levels", 40}}), "(accepted)");
}

TEST(PlanValidation, NamesTheBadField) {
  EXPECT_EQ(failing_field(json::array()), "body");
  EXPECT_EQ(failing_field(json{{"z_mni", 1}}), "z_mni");
  EXPECT_EQ(failing_field(json{{"z_min", "low"}}), "z_min");
  EXPECT_EQ(failing_field(json{{"z_min", 10}, {"z_max", 10}}), "z_max");
  EXPECT_EQ(failing_field(json{{"spacing", 0}}), "spacing");
  EXPECT_EQ(failing_field(json{{"spacing", -1}}), "spacing");
  EXPECT_EQ(failing_field(json{{"point_spacing", nullptr}}), "point_spacing");
  EXPECT_EQ(failing_field(json{{"levels", 2.5}}), "levels");
  EXPECT_EQ(failing_field(json{{"levels", 0}}), "levels");
  EXPECT_EQ(failing_field(json{{"levels", 10}, {"spacing", 1}}), "levels");
  EXPECT_EQ(failing_field(json{{"normal", {0, 0}}}), "normal");
  EXPECT_EQ(failing_field(json{{"normal", {0, 0, 0}}}), "normal");
  EXPECT_EQ(failing_field(json{{"normal", {0, "z", 1}}}), "normal[1]");
  EXPECT_EQ(failing_field(json{{"region_min", {0, 0}}, {"region_max", {10, 0}}}), "region_max[1]");
  EXPECT_EQ(failing_field(json{{"strategy", "spiral"}}), "strategy");
  EXPECT_EQ(failing_field(json{{"adaptive", 1}}), "adaptive");
  EXPECT_EQ(failing_field(json{{"max_refine_depth", 99}}), "max_refine_depth");
}

}  // namespace
}  // namespace lamina::protocol
