#include "daemon/device_factory.hpp"

#include <boost/asio/io_context.hpp>
#include <gtest/gtest.h>

#include "drivers/envelope_guard.hpp"
#include "drivers/sync.hpp"

namespace lamina::daemon {
namespace {

const char* const k_drivers[] = {
    "[machine]\ndriver = \"sim\"\n[sim]\nobject = \"box:10,10,10\"\n",
    "[machine]\ndriver = \"grbl\"\n[machine.serial]\ndevice = \"/dev/null\"\n",
    "[machine]\ndriver = \"modbus\"\n",
    "[machine]\ndriver = \"modbus\"\n[machine.modbus]\ntransport = \"rtu\"\n[machine.serial]\ndevice = \"/dev/null\"\n",
    "[machine]\nkind = \"arm\"\ndriver = \"arm\"\n[machine.serial]\ndevice = \"/dev/null\"\n[scan]\nstrategy = \"trace\"\n",
};

TEST(DeviceFactory, EveryDriverIsBehindTheEnvelopeGuard) {
  boost::asio::io_context io;
  for (const char* text : k_drivers) {
    const Config config = parse_config(text, "/tmp/lamina.toml");
    const auto device = make_device(config, io.get_executor(), nullptr);
    const auto guard = std::dynamic_pointer_cast<drivers::EnvelopeGuard>(device);
    ASSERT_TRUE(guard) << text;
    EXPECT_EQ(guard->envelope().min, config.machine.envelope.min) << text;
    EXPECT_EQ(guard->envelope().max, config.machine.envelope.max) << text;
    EXPECT_TRUE(guard->inner()) << text;
    EXPECT_EQ(device->info().name, guard->inner()->info().name) << text;
  }
}

TEST(DeviceFactory, TheGuardRefusesAMoveOutsideTheEnvelope) {
  boost::asio::io_context io;
  const Config config = parse_config("[machine]\nenvelope_max = [300, 300, 200]\n[sim]\nobject = \"box:10,10,10\"\n", "/tmp/lamina.toml");
  auto device = make_device(config, io.get_executor(), nullptr);
  std::optional<drivers::Result<drivers::Vec3>> moved;
  device->open([&](drivers::Result<void> r) {
    ASSERT_TRUE(r.ok());
    device->move_to({150, 150, 200.5}, 3000, [&](drivers::Result<drivers::Vec3> m) { moved = std::move(m); });
  });
  io.run();
  ASSERT_TRUE(moved);
  ASSERT_FALSE(moved->ok());
  EXPECT_EQ(moved->error().code, drivers::DeviceError::outside_envelope) << moved->error().message;
}

TEST(DeviceFactory, TheStatusNamesTheDeviceKindAndEndpoint) {
  const drivers::DeviceInfo info{"a name", drivers::MachineKind::table};
  auto summary = [&](const char* text) { return device_summary(parse_config(text, "/tmp/lamina.toml"), info); };
  EXPECT_EQ(summary(k_drivers[0]).endpoint, "in-process");
  EXPECT_EQ(summary(k_drivers[0]).kind, "table");
  EXPECT_EQ(summary(k_drivers[1]).driver, "grbl");
  EXPECT_EQ(summary(k_drivers[1]).endpoint, "/dev/null");
  EXPECT_EQ(summary(k_drivers[2]).endpoint, "tcp:127.0.0.1:1502");
  EXPECT_EQ(summary(k_drivers[3]).endpoint, "rtu:/dev/null");
  EXPECT_EQ(summary(k_drivers[4]).kind, "arm");
  EXPECT_EQ(summary(k_drivers[4]).name, "a name");
}

}  // namespace
}  // namespace lamina::daemon
