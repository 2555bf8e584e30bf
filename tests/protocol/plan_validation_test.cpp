#include "protocol/plan_validation.hpp"

#include <gtest/gtest.h>

namespace lamina::protocol {
namespace {

FieldError error_of(std::string_view body) {
  auto parsed = parse_plan_request(body);
  EXPECT_TRUE(std::holds_alternative<FieldError>(parsed)) << body;
  return std::holds_alternative<FieldError>(parsed) ? std::get<FieldError>(parsed) : FieldError{};
}

TEST(PlanRequest, ABadBodyNamesTheLineAndColumn) {
  const FieldError error = error_of("{\n  \"levels\": 20,\n  \"z_min\": \n}");
  EXPECT_EQ(error.field, "body");
  EXPECT_NE(error.message.find("request body:4:1:"), std::string::npos) << error.message;
  EXPECT_NE(error.message.find("not valid JSON"), std::string::npos) << error.message;
  EXPECT_EQ(error_of("[1, 2]").field, "body");
  EXPECT_EQ(error_of("\"levels\"").field, "body");
  EXPECT_NE(error_of("[1, 2]").message.find("JSON object"), std::string::npos);
}

TEST(PlanRequest, KnowsTheLineOfEachTopLevelField) {
  const auto parsed = parse_plan_request(
      "{\n  \"levels\": 20,\n  \"region_min\": [0,\n    0],\n  \"note\": {\"levels\": \"x\", \"z\": 1},"
      "\n  \"str\\\"ange\": \"a:b\"\n}");
  ASSERT_TRUE(std::holds_alternative<PlanRequest>(parsed));
  const auto& request = std::get<PlanRequest>(parsed);
  EXPECT_EQ(request.fields["levels"], 20);
  EXPECT_EQ(request.line_of("levels"), 2u) << "a nested key of the same name must not move it";
  EXPECT_EQ(request.line_of("region_min"), 3u);
  EXPECT_EQ(request.line_of("note"), 5u);
  EXPECT_EQ(request.line_of("str\"ange"), 6u);
  EXPECT_EQ(request.field_lines.count("z"), 0u);
  EXPECT_EQ(request.line_of("absent"), 1u);
}

TEST(PlanRequest, ADuplicateFieldKeepsItsLastLine) {
  const auto parsed = parse_plan_request("{\"levels\": 3,\n\"levels\": 4}");
  ASSERT_TRUE(std::holds_alternative<PlanRequest>(parsed));
  EXPECT_EQ(std::get<PlanRequest>(parsed).fields["levels"], 4);
  EXPECT_EQ(std::get<PlanRequest>(parsed).line_of("levels"), 2u);
}

}  // namespace
}  // namespace lamina::protocol
