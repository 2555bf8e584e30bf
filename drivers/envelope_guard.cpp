#include "drivers/envelope_guard.hpp"

namespace lamina::drivers {

namespace {

/// Complete a refused operation without running its handler inline (the
/// Device contract). The guard has no executor of its own, so it asks the
/// inner device for its status and answers from that completion, which the
/// inner device runs on its executor.
template <class T>
void refuse(Device& inner, Handler<T> done, Error error) {
  inner.query_status([done = std::move(done), error = std::move(error)](Result<DeviceStatus>) { done(error); });
}

}  // namespace

EnvelopeGuard::EnvelopeGuard(std::shared_ptr<Device> inner, Envelope envelope)
    : inner_(std::move(inner)), envelope_(envelope) {}

DeviceInfo EnvelopeGuard::info() const { return inner_->info(); }
void EnvelopeGuard::open(Handler<void> done) { inner_->open(std::move(done)); }
void EnvelopeGuard::close() { inner_->close(); }
void EnvelopeGuard::home(Handler<Vec3> done) { inner_->home(std::move(done)); }

void EnvelopeGuard::move_to(Vec3 target, double feed, Handler<Vec3> done) {
  if (auto ok = envelope_.check(target); !ok) return refuse<Vec3>(*inner_, std::move(done), ok.error());
  inner_->move_to(target, feed, std::move(done));
}

void EnvelopeGuard::probe(Vec3 target, double feed, Handler<ProbeOutcome> done) {
  if (auto ok = envelope_.check(target); !ok) return refuse<ProbeOutcome>(*inner_, std::move(done), ok.error());
  inner_->probe(target, feed, std::move(done));
}

void EnvelopeGuard::query_status(Handler<DeviceStatus> done) { inner_->query_status(std::move(done)); }
void EnvelopeGuard::stop() { inner_->stop(); }
void EnvelopeGuard::clear_alarm(Handler<void> done) { inner_->clear_alarm(std::move(done)); }
void EnvelopeGuard::start_stream(std::function<void(const ArmSample&)> on_sample, Handler<void> ended) {
  inner_->start_stream(std::move(on_sample), std::move(ended));
}
void EnvelopeGuard::stop_stream() { inner_->stop_stream(); }
bool EnvelopeGuard::can_scan_contours() const { return inner_->can_scan_contours(); }

void EnvelopeGuard::scan_contour(const ContourScanRequest& request, Handler<std::vector<ScanPoint>> done) {
  if (auto ok = envelope_.check(request.start); !ok)
    return refuse<std::vector<ScanPoint>>(*inner_, std::move(done), ok.error());
  inner_->scan_contour(request, std::move(done));
}

void EnvelopeGuard::machine_time(Handler<double> done) { inner_->machine_time(std::move(done)); }

}  // namespace lamina::drivers
