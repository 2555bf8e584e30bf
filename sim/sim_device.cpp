#include "sim/sim_device.hpp"

#include <boost/asio/post.hpp>
#include <boost/asio/steady_timer.hpp>
#include <boost/asio/strand.hpp>
#include <spdlog/spdlog.h>

#include <cmath>
#include <optional>

#include "drivers/errors.hpp"

namespace lamina::sim {

using drivers::DeviceError;
using drivers::DeviceState;
using drivers::Error;
using drivers::Result;

struct SimDevice::Impl {
  Impl(boost::asio::any_io_executor executor, std::unique_ptr<Machine> m, SimDeviceOptions o)
      : strand(boost::asio::make_strand(executor)), machine(std::move(m)), options(std::move(o)), timer(strand) {}

  boost::asio::strand<boost::asio::any_io_executor> strand;
  std::unique_ptr<Machine> machine;
  SimDeviceOptions options;
  DeviceState state = DeviceState::disconnected;
  int alarm_code = 0;
  std::string detail;

  /// The motion in progress, if any.
  boost::asio::steady_timer timer;
  bool pending = false;
  bool will_time_out = false;
  std::uint64_t operation = 0;  ///< id of the motion in progress; stale timer completions compare it
  Motion motion;
  std::chrono::steady_clock::time_point started;
  std::function<void()> on_done;
  std::function<void(Error)> on_error;

  std::chrono::nanoseconds real_time(double machine_s) const {
    if (!(options.time_scale > 0) || !std::isfinite(options.time_scale) || machine_s <= 0)
      return std::chrono::nanoseconds{0};
    return std::chrono::duration_cast<std::chrono::nanoseconds>(
        std::chrono::duration<double>(machine_s / options.time_scale));
  }
  double elapsed_machine_s() const {
    const std::chrono::duration<double> real = std::chrono::steady_clock::now() - started;
    if (!(options.time_scale > 0) || !std::isfinite(options.time_scale)) return motion.duration_s;
    return std::min(motion.duration_s, real.count() * options.time_scale);
  }

  /// Why a command cannot start now, if it cannot.
  std::optional<Error> not_ready(bool allowed_in_alarm) const {
    if (state == DeviceState::disconnected)
      return drivers::make_error(DeviceError::not_open, "the simulated device is not open");
    if (pending) return drivers::make_error(DeviceError::busy, "another motion is in progress");
    if (state == DeviceState::alarm && !allowed_in_alarm)
      return drivers::make_error(DeviceError::alarm, "the machine is in alarm (" + detail + "): clear the alarm first");
    return std::nullopt;
  }

  /// Errors that a real controller answers with an alarm.
  void maybe_alarm(const Error& error) {
    int code = 0;
    if (error.code == DeviceError::outside_envelope) code = k_alarm_soft_limit;
    if (error.code == DeviceError::probe_in_contact) code = k_alarm_probe_contact;
    if (code == 0) return;
    state = DeviceState::alarm;
    alarm_code = code;
    detail = error.message;
    if (options.logger) options.logger->warn("sim device alarm {}: {}", code, error.message);
  }

  /// Cut the motion in progress at the elapsed machine time and fail it.
  void cut(Error error, DeviceState next) {
    if (!pending) return;
    machine->interrupt(motion, elapsed_machine_s());
    pending = false;
    ++operation;
    timer.cancel();
    state = next;
    auto fail = std::move(on_error);
    on_done = nullptr;
    on_error = nullptr;
    fail(std::move(error));
  }
};

std::shared_ptr<SimDevice> SimDevice::create(boost::asio::any_io_executor executor, std::unique_ptr<Machine> machine,
                                             SimDeviceOptions options) {
  return std::shared_ptr<SimDevice>(
      new SimDevice(std::make_unique<Impl>(std::move(executor), std::move(machine), std::move(options))));
}

SimDevice::SimDevice(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
SimDevice::~SimDevice() {
  // What the run cost the machine, as lamina-sim prints it at exit (the
  // end-to-end scenarios read both).
  if (impl_ && impl_->options.logger)
    impl_->options.logger->info("in-process machine: machine time {:.3f} s, {} refused moves",
                                impl_->machine->machine_time_s(), impl_->machine->refused_moves());
}

drivers::DeviceInfo SimDevice::info() const { return {impl_->options.name, drivers::MachineKind::table}; }

void SimDevice::open(drivers::Handler<void> done) {
  boost::asio::post(impl_->strand, [self = shared_from_this(), done = std::move(done)] {
    Impl& d = *self->impl_;
    if (d.state == DeviceState::disconnected) {
      d.state = DeviceState::idle;
      d.detail.clear();
    }
    done(Result<void>{});
  });
}

void SimDevice::close() {
  boost::asio::post(impl_->strand, [self = shared_from_this()] {
    Impl& d = *self->impl_;
    d.cut(drivers::make_error(DeviceError::stopped, "the device was closed during the motion"),
          DeviceState::disconnected);
    d.state = DeviceState::disconnected;
  });
}

namespace {

/// Start the motion `result` on the device: complete it after its machine
/// time (scaled), or fail it at once.
template <class T, class Finish>
void run_motion(const std::shared_ptr<SimDevice>& self, SimDevice::Impl& d, Result<Motion> result, DeviceState moving,
                drivers::Handler<T> done, Finish finish) {
  if (!result.ok()) {
    d.maybe_alarm(result.error());
    done(result.error());
    return;
  }
  d.motion = std::move(result).value();
  d.pending = true;
  d.state = moving;
  d.started = std::chrono::steady_clock::now();
  const auto real = d.real_time(d.motion.duration_s);
  d.will_time_out = real > d.options.timeout;
  const std::uint64_t id = ++d.operation;
  auto shared_done = std::make_shared<drivers::Handler<T>>(std::move(done));
  d.on_done = [shared_done, finish, &d] { (*shared_done)(finish(d.motion)); };
  d.on_error = [shared_done](Error e) { (*shared_done)(std::move(e)); };
  d.timer.expires_after(d.will_time_out ? std::chrono::duration_cast<std::chrono::nanoseconds>(d.options.timeout) : real);
  d.timer.async_wait([self, device = &d, id](const boost::system::error_code& ec) {
    SimDevice::Impl& dev = *device;  // alive: `self` owns it
    if (ec || id != dev.operation || !dev.pending) return;
    if (dev.will_time_out) {
      dev.cut(drivers::make_error(DeviceError::timeout, "the motion did not end within the operation timeout"),
              DeviceState::idle);
      return;
    }
    dev.pending = false;
    dev.state = DeviceState::idle;
    auto finish_now = std::move(dev.on_done);
    dev.on_done = nullptr;
    dev.on_error = nullptr;
    finish_now();
  });
}

}  // namespace

void SimDevice::home(drivers::Handler<drivers::Vec3> done) {
  boost::asio::post(impl_->strand, [self = shared_from_this(), done = std::move(done)]() mutable {
    Impl& d = *self->impl_;
    if (auto e = d.not_ready(true)) return done(*e);
    d.alarm_code = 0;
    d.detail.clear();
    run_motion<drivers::Vec3>(self, d, d.machine->home(), DeviceState::homing, std::move(done),
                              [](const Motion& m) { return Result<drivers::Vec3>(m.end); });
  });
}

void SimDevice::move_to(drivers::Vec3 target, double feed_mm_per_min, drivers::Handler<drivers::Vec3> done) {
  boost::asio::post(impl_->strand, [self = shared_from_this(), target, feed_mm_per_min, done = std::move(done)]() mutable {
    Impl& d = *self->impl_;
    if (auto e = d.not_ready(false)) return done(*e);
    run_motion<drivers::Vec3>(self, d, d.machine->move(target, feed_mm_per_min), DeviceState::moving, std::move(done),
                              [](const Motion& m) { return Result<drivers::Vec3>(m.end); });
  });
}

void SimDevice::probe(drivers::Vec3 target, double feed_mm_per_min, drivers::Handler<drivers::ProbeOutcome> done) {
  boost::asio::post(impl_->strand, [self = shared_from_this(), target, feed_mm_per_min, done = std::move(done)]() mutable {
    Impl& d = *self->impl_;
    if (auto e = d.not_ready(false)) return done(*e);
    run_motion<drivers::ProbeOutcome>(self, d, d.machine->probe(target, feed_mm_per_min), DeviceState::probing,
                                      std::move(done), [](const Motion& m) {
                                        return Result<drivers::ProbeOutcome>(
                                            drivers::ProbeOutcome{m.touched, m.touched ? m.touch_position : m.end});
                                      });
  });
}

void SimDevice::query_status(drivers::Handler<drivers::DeviceStatus> done) {
  boost::asio::post(impl_->strand, [self = shared_from_this(), done = std::move(done)] {
    Impl& d = *self->impl_;
    drivers::DeviceStatus status;
    status.state = d.state;
    status.position = d.pending ? d.motion.at(d.elapsed_machine_s()) : d.machine->position();
    status.homed = d.machine->homed();
    status.alarm_code = d.state == DeviceState::alarm ? d.alarm_code : 0;
    status.detail = d.detail;
    done(status);
  });
}

void SimDevice::stop() {
  boost::asio::post(impl_->strand, [self = shared_from_this()] {
    Impl& d = *self->impl_;
    d.cut(drivers::make_error(DeviceError::stopped, "the motion was stopped"), DeviceState::idle);
  });
}

void SimDevice::clear_alarm(drivers::Handler<void> done) {
  boost::asio::post(impl_->strand, [self = shared_from_this(), done = std::move(done)] {
    Impl& d = *self->impl_;
    if (d.state == DeviceState::disconnected)
      return done(drivers::make_error(DeviceError::not_open, "the simulated device is not open"));
    if (d.state == DeviceState::alarm) {
      d.state = DeviceState::idle;
      d.alarm_code = 0;
      d.detail.clear();
    }
    done(Result<void>{});
  });
}

void SimDevice::start_stream(std::function<void(const drivers::ArmSample&)>, drivers::Handler<void> ended) {
  boost::asio::post(impl_->strand, [ended = std::move(ended)] {
    ended(drivers::make_error(DeviceError::unsupported, "the in-process simulated table has no sample stream"));
  });
}

void SimDevice::stop_stream() {}

void SimDevice::machine_time(drivers::Handler<double> done) {
  boost::asio::post(impl_->strand,
                    [self = shared_from_this(), done = std::move(done)] { done(self->impl_->machine->machine_time_s()); });
}

}  // namespace lamina::sim
