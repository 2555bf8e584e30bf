#include "drivers/envelope_guard.hpp"
#include <cmath>

#include <boost/asio/io_context.hpp>
#include <boost/asio/post.hpp>
#include <gtest/gtest.h>

namespace lamina::drivers {
namespace {

/// A table that records what reaches it and completes on its io_context.
class RecordingTable final : public Device {
public:
  explicit RecordingTable(boost::asio::io_context& io) : io_(io) {}
  DeviceInfo info() const override { return {"recording table", MachineKind::table}; }
  void open(Handler<void> done) override { post(std::move(done), Result<void>{}); }
  void close() override {}
  void home(Handler<Vec3> done) override { post(std::move(done), Result<Vec3>{Vec3{}}); }
  void move_to(Vec3 target, double, Handler<Vec3> done) override {
    moves.push_back(target);
    post(std::move(done), Result<Vec3>{target});
  }
  void probe(Vec3 target, double, Handler<ProbeOutcome> done) override {
    probes.push_back(target);
    post(std::move(done), Result<ProbeOutcome>{ProbeOutcome{false, target}});
  }
  void query_status(Handler<DeviceStatus> done) override { post(std::move(done), Result<DeviceStatus>{DeviceStatus{}}); }
  void stop() override {}
  void clear_alarm(Handler<void> done) override { post(std::move(done), Result<void>{}); }
  void start_stream(std::function<void(const ArmSample&)>, Handler<void> ended) override {
    post(std::move(ended), Result<void>{make_error(DeviceError::unsupported, "table")});
  }
  void stop_stream() override {}

  std::vector<Vec3> moves, probes;

private:
  template <class T>
  void post(Handler<T> h, Result<T> r) {
    boost::asio::post(io_, [h = std::move(h), r = std::move(r)]() mutable { h(std::move(r)); });
  }
  boost::asio::io_context& io_;
};

TEST(EnvelopeGuard, RefusesOutsideTargetsBeforeTheDriverSeesThem) {
  boost::asio::io_context io;
  auto table = std::make_shared<RecordingTable>(io);
  EnvelopeGuard guard(table, Envelope{{0, 0, 0}, {100, 100, 50}});
  std::vector<Error> errors;
  int completed = 0;
  guard.move_to({50, 50, 10}, 0, [&](Result<Vec3> r) { completed += r.ok(); });
  guard.move_to({50, 50, 51}, 0, [&](Result<Vec3> r) { errors.push_back(r.error()); });
  guard.probe({-0.001, 10, 10}, 100, [&](Result<ProbeOutcome> r) { errors.push_back(r.error()); });
  guard.probe({10, 10, 10}, 100, [&](Result<ProbeOutcome> r) { completed += r.ok(); });
  guard.move_to({std::nan(""), 0, 0}, 0, [&](Result<Vec3> r) { errors.push_back(r.error()); });
  EXPECT_TRUE(errors.empty()) << "a handler ran inline";
  io.run();
  EXPECT_EQ(completed, 2);
  ASSERT_EQ(errors.size(), 3u);
  for (const auto& e : errors) EXPECT_EQ(e.code, DeviceError::outside_envelope) << e.message;
  EXPECT_NE(errors[0].message.find("Z=51"), std::string::npos) << errors[0].message;
  ASSERT_EQ(table->moves.size(), 1u);
  ASSERT_EQ(table->probes.size(), 1u);
  EXPECT_EQ(table->moves[0], (Vec3{50, 50, 10}));
}

TEST(EnvelopeGuard, TheEnvelopeEdgeIsInside) {
  boost::asio::io_context io;
  auto table = std::make_shared<RecordingTable>(io);
  EnvelopeGuard guard(table, Envelope{{0, 0, 0}, {100, 100, 50}});
  guard.move_to({100, 0, 50}, 0, [](Result<Vec3> r) { EXPECT_TRUE(r.ok()); });
  io.run();
  EXPECT_EQ(table->moves.size(), 1u);
}

}  // namespace
}  // namespace lamina::drivers
