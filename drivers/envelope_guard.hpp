#pragma once
// A Device decorator that refuses any move or probe whose target lies outside
// the work envelope before the wrapped driver sees it (DESIGN.md section 5:
// never command a move outside). The daemon wraps every driver in one
// (daemon/device_factory.cpp, make_device), so the rule holds even for a
// driver that forgets its own check.

#include <memory>

#include "drivers/device.hpp"
#include "drivers/envelope.hpp"

namespace lamina::drivers {

class EnvelopeGuard final : public Device {
public:
  EnvelopeGuard(std::shared_ptr<Device> inner, Envelope envelope);

  DeviceInfo info() const override;
  void open(Handler<void> done) override;
  void close() override;
  void home(Handler<Vec3> done) override;
  /// outside_envelope (handler posted through the inner device's executor
  /// rules: never inline) when the target is outside; else delegated.
  void move_to(Vec3 target, double feed_mm_per_min, Handler<Vec3> done) override;
  void probe(Vec3 target, double feed_mm_per_min, Handler<ProbeOutcome> done) override;
  void query_status(Handler<DeviceStatus> done) override;
  void stop() override;
  void clear_alarm(Handler<void> done) override;
  void start_stream(std::function<void(const ArmSample&)> on_sample, Handler<void> ended) override;
  void stop_stream() override;
  bool can_scan_contours() const override;
  /// outside_envelope when the scan's start lies outside; else delegated
  /// (the inner driver bounds the scan itself).
  void scan_contour(const ContourScanRequest& request, Handler<std::vector<ScanPoint>> done) override;
  void machine_time(Handler<double> done) override;  ///< the wrapped device's clock

  const Envelope& envelope() const noexcept { return envelope_; }
  /// The driver it guards (for what the Device interface does not reach).
  const std::shared_ptr<Device>& inner() const noexcept { return inner_; }

private:
  std::shared_ptr<Device> inner_;
  Envelope envelope_;
};

}  // namespace lamina::drivers
