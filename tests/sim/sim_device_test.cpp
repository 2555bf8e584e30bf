// SimDevice: the in-process machine through the Device interface, driven
// from a test thread with drivers::wait while an io_context runs elsewhere.

#include "sim/sim_device.hpp"

#include <gtest/gtest.h>

#include <boost/asio/executor_work_guard.hpp>
#include <boost/asio/io_context.hpp>
#include <chrono>
#include <cmath>
#include <thread>

#include "drivers/errors.hpp"
#include "drivers/sync.hpp"
#include "sim/part.hpp"
#include "sim/primitives.hpp"

namespace lamina::sim {
namespace {

using drivers::DeviceError;
using drivers::DeviceState;
using drivers::wait;

std::shared_ptr<const Part> sphere() {
  // Tessellated to 0.05 mm: loads fast; the physics is tested in machine_test.
  static const auto part = Part::from_mesh(make_sphere(25, 0.05), PartOptions{1.0, Vec3{150, 150, 50}, false, nullptr});
  return part;
}

/// An io_context on its own thread, and a device on it.
class SimDeviceTest : public ::testing::Test {
protected:
  void start(double time_scale, std::chrono::milliseconds timeout = std::chrono::milliseconds{20000}) {
    SimDeviceOptions options;
    options.time_scale = time_scale;
    options.timeout = timeout;
    device_ = SimDevice::create(io_.get_executor(), std::make_unique<Machine>(sphere(), MachineOptions{}), options);
    thread_ = std::thread([this] { io_.run(); });
    ASSERT_TRUE(wait<void>([&](auto h) { device_->open(h); }).ok());
  }
  void TearDown() override {
    if (device_) device_->close();
    work_.reset();
    if (thread_.joinable()) thread_.join();
  }
  drivers::DeviceStatus status() {
    auto s = wait<drivers::DeviceStatus>([&](auto h) { device_->query_status(h); });
    EXPECT_TRUE(s.ok());
    return s.ok() ? s.value() : drivers::DeviceStatus{};
  }

  boost::asio::io_context io_;
  boost::asio::executor_work_guard<boost::asio::io_context::executor_type> work_{io_.get_executor()};
  std::thread thread_;
  std::shared_ptr<SimDevice> device_;
};

TEST_F(SimDeviceTest, HomeMoveProbeThroughTheDeviceInterface) {
  start(1e4);
  EXPECT_EQ(status().state, DeviceState::idle);
  EXPECT_FALSE(status().homed);
  auto homed = wait<Vec3>([&](auto h) { device_->home(h); });
  ASSERT_TRUE(homed.ok()) << homed.error().message;
  EXPECT_EQ(homed.value(), (Vec3{0, 0, 200}));
  EXPECT_TRUE(status().homed);
  auto moved = wait<Vec3>([&](auto h) { device_->move_to({150, 150, 150}, 3000, h); });
  ASSERT_TRUE(moved.ok()) << moved.error().message;
  auto hit = wait<drivers::ProbeOutcome>([&](auto h) { device_->probe({150, 150, 80}, 300, h); });
  ASSERT_TRUE(hit.ok()) << hit.error().message;
  EXPECT_TRUE(hit->touched);
  EXPECT_NEAR(hit->position.z, 50 + 50 + 1, 0.05);
  EXPECT_EQ(status().state, DeviceState::idle);
  auto back = wait<Vec3>([&](auto h) { device_->move_to({150, 150, 150}, 3000, h); });
  ASSERT_TRUE(back.ok());
  auto miss = wait<drivers::ProbeOutcome>([&](auto h) { device_->probe({20, 20, 150}, 3000, h); });
  ASSERT_TRUE(miss.ok());
  EXPECT_FALSE(miss->touched);
  EXPECT_EQ(miss->position, (Vec3{20, 20, 150}));
  auto time = wait<double>([&](auto h) { device_->machine_time(h); });
  ASSERT_TRUE(time.ok());
  EXPECT_GT(time.value(), 1.0);  // seconds of machine time, in milliseconds of real time
}

TEST_F(SimDeviceTest, ProbeInContactAndSoftLimitRaiseAlarmsThatClear) {
  start(1e4);
  ASSERT_TRUE(wait<Vec3>([&](auto h) { device_->home(h); }).ok());
  auto outside = wait<Vec3>([&](auto h) { device_->move_to({400, 0, 0}, 1000, h); });
  ASSERT_FALSE(outside.ok());
  EXPECT_EQ(outside.error().code, DeviceError::outside_envelope);
  EXPECT_EQ(status().state, DeviceState::alarm);
  EXPECT_EQ(status().alarm_code, k_alarm_soft_limit);
  auto refused = wait<Vec3>([&](auto h) { device_->move_to({10, 10, 150}, 1000, h); });
  ASSERT_FALSE(refused.ok());
  EXPECT_EQ(refused.error().code, DeviceError::alarm);
  ASSERT_TRUE(wait<void>([&](auto h) { device_->clear_alarm(h); }).ok());
  EXPECT_EQ(status().state, DeviceState::idle);

  ASSERT_TRUE(wait<Vec3>([&](auto h) { device_->move_to({150, 150, 150}, 3000, h); }).ok());
  ASSERT_TRUE(wait<drivers::ProbeOutcome>([&](auto h) { device_->probe({150, 150, 80}, 300, h); }).ok());
  auto again = wait<drivers::ProbeOutcome>([&](auto h) { device_->probe({150, 150, 80}, 300, h); });
  ASSERT_FALSE(again.ok());
  EXPECT_EQ(again.error().code, DeviceError::probe_in_contact);
  EXPECT_EQ(status().state, DeviceState::alarm);
  EXPECT_EQ(status().alarm_code, k_alarm_probe_contact);
  ASSERT_TRUE(wait<void>([&](auto h) { device_->clear_alarm(h); }).ok());
  EXPECT_TRUE(wait<Vec3>([&](auto h) { device_->move_to({150, 150, 150}, 3000, h); }).ok());
}

TEST_F(SimDeviceTest, StopCutsTheMotionAndBusyRefusesASecondOne) {
  start(1.0);  // real time: 100 mm at 600 mm/min takes 10 s
  ASSERT_TRUE(wait<Vec3>([&](auto h) { device_->home(h); }).ok());  // already at home: no travel
  std::promise<drivers::Result<Vec3>> done;
  auto future = done.get_future();
  device_->move_to({0, 0, 100}, 600, [&](drivers::Result<Vec3> r) { done.set_value(std::move(r)); });
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  EXPECT_EQ(status().state, DeviceState::moving);
  const double z_moving = status().position.z;
  EXPECT_LT(z_moving, 200);
  auto busy = wait<Vec3>([&](auto h) { device_->move_to({10, 10, 100}, 600, h); });
  ASSERT_FALSE(busy.ok());
  EXPECT_EQ(busy.error().code, DeviceError::busy);
  device_->stop();
  auto stopped = future.get();
  ASSERT_FALSE(stopped.ok());
  EXPECT_EQ(stopped.error().code, DeviceError::stopped);
  const auto after = status();
  EXPECT_EQ(after.state, DeviceState::idle);
  EXPECT_LT(after.position.z, z_moving);   // it moved on a little after the first status
  EXPECT_GT(after.position.z, 150);         // but stopped far from the target
}

TEST_F(SimDeviceTest, LongMotionTimesOut) {
  start(1.0, std::chrono::milliseconds{100});
  ASSERT_TRUE(wait<Vec3>([&](auto h) { device_->home(h); }).ok());  // already at home: no travel
  auto moved = wait<Vec3>([&](auto h) { device_->move_to({0, 0, 100}, 600, h); });  // 10 s > 100 ms
  ASSERT_FALSE(moved.ok());
  EXPECT_EQ(moved.error().code, DeviceError::timeout);
  EXPECT_EQ(status().state, DeviceState::idle);
  EXPECT_LT(status().position.z, 200);  // stopped part-way
  EXPECT_GT(status().position.z, 100);
}

TEST_F(SimDeviceTest, HandlersAreNeverInvokedInline) {
  SimDeviceOptions options;
  device_ = SimDevice::create(io_.get_executor(), std::make_unique<Machine>(sphere(), MachineOptions{}), options);
  bool opened = false, streamed = false;
  drivers::Result<void> stream_result;
  device_->open([&](drivers::Result<void> r) { opened = r.ok(); });
  device_->start_stream([](const drivers::ArmSample&) {}, [&](drivers::Result<void> r) {
    streamed = true;
    stream_result = r;
  });
  EXPECT_FALSE(opened);  // the io_context has not run yet
  EXPECT_FALSE(streamed);
  io_.poll();
  EXPECT_TRUE(opened);
  ASSERT_TRUE(streamed);
  ASSERT_FALSE(stream_result.ok());
  EXPECT_EQ(stream_result.error().code, DeviceError::unsupported);
}

TEST_F(SimDeviceTest, ClosedDeviceRefuses) {
  start(1e4);
  device_->close();
  auto r = wait<Vec3>([&](auto h) { device_->home(h); });
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().code, DeviceError::not_open);
  EXPECT_EQ(status().state, DeviceState::disconnected);
}

}  // namespace
}  // namespace lamina::sim
