#include "drivers/envelope.hpp"

#include <cmath>
#include <limits>

#include <gtest/gtest.h>

namespace lamina::drivers {
namespace {

const Envelope k_envelope{{0, 0, 0}, {300, 300, 200}};

TEST(Envelope, AcceptsTargetsInsideAndOnTheBoundary) {
  EXPECT_TRUE(k_envelope.check({150, 150, 100}).ok());
  EXPECT_TRUE(k_envelope.check({0, 300, 200}).ok());
}

TEST(Envelope, RefusesTargetsOutsideAndNamesTheAxis) {
  const auto r = k_envelope.check({150, 150, 200.001});
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().code, DeviceError::outside_envelope);
  EXPECT_NE(r.error().message.find("Z=200.0010"), std::string::npos) << r.error().message;
  EXPECT_FALSE(k_envelope.check({-0.5, 0, 0}).ok());
}

TEST(Envelope, RefusesNonFiniteTargets) {
  EXPECT_FALSE(k_envelope.check({std::numeric_limits<double>::quiet_NaN(), 1, 1}).ok());
  EXPECT_FALSE(k_envelope.check({1, std::numeric_limits<double>::infinity(), 1}).ok());
}

TEST(DeviceErrors, HaveACategoryAndAMessage) {
  const std::error_code code = DeviceError::timeout;
  EXPECT_EQ(code.category().name(), std::string("lamina.device"));
  EXPECT_NE(code.message().find("timeout"), std::string::npos);
}

}  // namespace
}  // namespace lamina::drivers
