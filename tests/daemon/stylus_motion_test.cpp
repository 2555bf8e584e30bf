// StylusMotion against the simulated machine: a diamond (an octahedron
// standing on its tip) overhangs the space beside its lower half, so a
// straight lift from there would drive the ball into the part (the
// simulator refuses such a move, as a real table would crash).
#include "daemon/stylus_motion.hpp"

#include <boost/asio/executor_work_guard.hpp>
#include <boost/asio/io_context.hpp>

#include <cmath>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "drivers/sync.hpp"
#include "sim/machine.hpp"
#include "sim/part.hpp"
#include "sim/sim_device.hpp"

namespace lamina::daemon {
namespace {

using drivers::Vec3;

class StylusMotionTest : public ::testing::Test {
protected:
  StylusMotionTest() {
    // Corners 40 mm from its centre (150, 150, 40): the widest section, at
    // z = 40, reaches x = 190; at z = 10 it is 10 mm across each way.
    sim::TriangleMesh diamond;
    diamond.vertices = {{40, 0, 0}, {-40, 0, 0}, {0, 40, 0}, {0, -40, 0}, {0, 0, 40}, {0, 0, -40}};
    diamond.triangles = {{4, 0, 2}, {4, 2, 1}, {4, 1, 3}, {4, 3, 0}, {5, 2, 0}, {5, 1, 2}, {5, 3, 1}, {5, 0, 3}};
    sim::PartOptions part;
    part.place = sim::Vec3{150, 150, 0};
    sim::MachineOptions machine;
    machine.require_homing = false;
    machine.home_position = {250, 150, 120};
    sim::SimDeviceOptions options;
    options.time_scale = 1000;
    device_ = sim::SimDevice::create(io_.get_executor(),
                                     std::make_unique<sim::Machine>(sim::Part::from_mesh(diamond, part), machine), options);
    thread_ = std::thread([this] { io_.run(); });
    EXPECT_TRUE(drivers::wait<void>([&](auto h) { device_->open(h); }));
    EXPECT_TRUE(drivers::wait<Vec3>([&](auto h) { device_->home(h); }));
  }
  ~StylusMotionTest() override {
    device_->close();
    work_.reset();
    thread_.join();
  }
  Vec3 position() {
    auto status = drivers::wait<drivers::DeviceStatus>([&](auto h) { device_->query_status(h); });
    EXPECT_TRUE(status);
    return status ? status->position : Vec3{};
  }

  boost::asio::io_context io_;
  boost::asio::executor_work_guard<boost::asio::io_context::executor_type> work_ = boost::asio::make_work_guard(io_);
  std::shared_ptr<sim::SimDevice> device_;
  std::thread thread_;
};

TEST_F(StylusMotionTest, RisesStraightUpTheColumnItCameDown) {
  StylusMotion stylus(*device_, 120, 3000);
  ASSERT_TRUE(stylus.move({250, 150, 120}));
  ASSERT_TRUE(stylus.move({250, 150, 10}));
  ASSERT_TRUE(stylus.rise(120));
  const Vec3 p = position();
  EXPECT_NEAR(p.x, 250, 1e-6);
  EXPECT_NEAR(p.z, 120, 1e-6);
  EXPECT_EQ(stylus.guarded_moves(), 0u);
  EXPECT_EQ(stylus.retraces(), 0u);
}

TEST_F(StylusMotionTest, UnderAnOverhangItGoesBackTheWayItCameAndRisesThere) {
  StylusMotion stylus(*device_, 120, 3000);
  ASSERT_TRUE(stylus.move({250, 150, 120}));
  ASSERT_TRUE(stylus.move({250, 150, 10}));
  // Under the diamond's upper half: free at z = 10, but straight above, the
  // ball would meet its lower faces below z = 40.
  ASSERT_TRUE(stylus.move({186, 150, 10}));
  // The straight lift the old code made is refused by the machine.
  auto straight = drivers::wait<Vec3>([&](auto h) { device_->move_to({186, 150, 120}, 3000, h); });
  ASSERT_FALSE(straight);
  EXPECT_EQ(straight.error().code, drivers::DeviceError::probe_in_contact);
  ASSERT_TRUE(drivers::wait<void>([&](auto h) { device_->clear_alarm(h); }));

  auto risen = stylus.rise(120);
  ASSERT_TRUE(risen) << risen.error().message;
  const Vec3 p = position();
  EXPECT_NEAR(p.x, 250, 1e-6);  // out the way it came in, then up
  EXPECT_NEAR(p.y, 150, 1e-6);
  EXPECT_NEAR(p.z, 120, 1e-6);
  EXPECT_EQ(stylus.guarded_moves(), 1u);  // the lift was tried guarded: it touched
  EXPECT_EQ(stylus.retraces(), 1u);
}

TEST_F(StylusMotionTest, AGuardedMoveThatTouchesBacksOffToWhereItStarted) {
  StylusMotion stylus(*device_, 120, 3000);
  ASSERT_TRUE(stylus.move({250, 150, 120}));
  ASSERT_TRUE(stylus.move({250, 150, 40}));
  auto guarded = stylus.guarded({100, 150, 40}, 300);  // at the diamond's corner
  ASSERT_TRUE(guarded);
  EXPECT_TRUE(guarded->touched);
  EXPECT_NEAR(guarded->position.x, 191, 1e-3);  // ball centre at contact: the corner plus r
  const Vec3 p = position();
  EXPECT_NEAR(p.x, 250, 1e-6);
  EXPECT_NEAR(p.z, 40, 1e-6);
}

TEST_F(StylusMotionTest, AGuardedMoveFirstInAScanBacksOffToWhereTheStylusStood) {
  // Nothing moved through StylusMotion yet: it asks where the stylus is.
  ASSERT_TRUE(drivers::wait<Vec3>([&](auto h) { device_->move_to({250, 150, 40}, 3000, h); }));
  StylusMotion stylus(*device_, 120, 3000);
  auto guarded = stylus.guarded({100, 150, 40}, 300);
  ASSERT_TRUE(guarded);
  EXPECT_TRUE(guarded->touched);
  const Vec3 p = position();
  EXPECT_NEAR(p.x, 250, 1e-6);
  EXPECT_NEAR(p.z, 40, 1e-6);
}

TEST_F(StylusMotionTest, AMissIsOnTheTrailAndTheRetraceEndsAtClearance) {
  StylusMotion stylus(*device_, 120, 3000);
  ASSERT_TRUE(stylus.move({250, 150, 120}));
  ASSERT_TRUE(stylus.move({250, 150, 10}));
  auto missed = stylus.probe({186, 150, 10}, 300);  // passes under the upper half
  ASSERT_TRUE(missed);
  EXPECT_FALSE(missed->touched);
  ASSERT_TRUE(stylus.retrace());
  const Vec3 p = position();
  EXPECT_NEAR(p.x, 250, 1e-6);
  EXPECT_NEAR(p.z, 120, 1e-6);
}

TEST_F(StylusMotionTest, TellsEveryPositionTheMachineReports) {
  StylusMotion stylus(*device_, 120, 3000);
  std::vector<Vec3> seen;
  stylus.on_position([&](const Vec3& p) { seen.push_back(p); });
  ASSERT_TRUE(stylus.move({250, 150, 120}));
  ASSERT_TRUE(stylus.move({250, 150, 10}));
  auto touched = stylus.guarded({150, 150, 10}, 300);  // into the lower half: a touch, then back off
  ASSERT_TRUE(touched);
  ASSERT_TRUE(touched->touched);
  ASSERT_TRUE(stylus.rise(120));
  // Each move's end, the touch itself, the back-off, the status rise() asks
  // for and its way up; the last is where the machine stands.
  ASSERT_EQ(seen.size(), 6u);
  EXPECT_NEAR(seen[1].z, 10, 1e-6);
  EXPECT_NEAR(seen[2].x, touched->position.x, 1e-9);
  EXPECT_LT(seen[2].x, 250);
  EXPECT_NEAR(seen[3].x, 250, 1e-6);  // backed off to where the move started
  const Vec3 now = position();
  EXPECT_NEAR(seen.back().x, now.x, 1e-9);
  EXPECT_NEAR(seen.back().y, now.y, 1e-9);
  EXPECT_NEAR(seen.back().z, now.z, 1e-9);
}

}  // namespace
}  // namespace lamina::daemon
