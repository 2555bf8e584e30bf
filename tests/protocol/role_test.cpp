#include "protocol/role.hpp"

#include <gtest/gtest.h>

namespace lamina::protocol {
namespace {

TEST(Role, OnlyOperatorsMayUseOperatorEndpoints) {
  EXPECT_TRUE(allows(Role::operator_, Role::operator_));
  EXPECT_TRUE(allows(Role::operator_, Role::viewer));
  EXPECT_TRUE(allows(Role::viewer, Role::viewer));
  EXPECT_FALSE(allows(Role::viewer, Role::operator_));
}

TEST(Role, ParsesTheTokensFileNames) {
  EXPECT_EQ(parse_role("viewer"), Role::viewer);
  EXPECT_EQ(parse_role("operator"), Role::operator_);
  EXPECT_EQ(parse_role("admin"), std::nullopt);
  EXPECT_EQ(parse_role("Operator"), std::nullopt);
  EXPECT_STREQ(to_string(Role::operator_), "operator");
}

}  // namespace
}  // namespace lamina::protocol
