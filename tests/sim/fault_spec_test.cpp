#include "sim/fault_spec.hpp"

#include <gtest/gtest.h>

namespace lamina::sim {
namespace {

TEST(FaultSpec, EmptyMeansNoFault) { EXPECT_FALSE(parse_fault_spec("").any()); }

TEST(FaultSpec, ParsesACommaList) {
  const auto f = parse_fault_spec("drop=0.01,delay=20,disconnect-commands=5,reconnect-after=1.5,alarm-at=7");
  EXPECT_DOUBLE_EQ(f.drop_probability, 0.01);
  EXPECT_DOUBLE_EQ(f.delay_ms, 20);
  EXPECT_EQ(f.disconnect_after_commands, 5u);
  EXPECT_EQ(f.reconnect_after_s, 1.5);
  EXPECT_EQ(f.alarm_at_command, 7u);
  EXPECT_TRUE(f.any());
}

TEST(FaultSpec, NamesTheBadItem) {
  for (const char* bad : {"drop=2", "drop", "nope=1", "alarm-at=0", "alarm-at=1.5", "delay=-3", "delay=1e308", "miss=0.1,,"}) {
    try {
      parse_fault_spec(bad);
      ADD_FAILURE() << "accepted " << bad;
    } catch (const FaultSpecError& e) {
      EXPECT_NE(std::string(e.what()).find("--fault"), std::string::npos) << e.what();
    }
  }
}

}  // namespace
}  // namespace lamina::sim
