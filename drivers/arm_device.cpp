#include "drivers/arm_device.hpp"

#include <optional>

#include <boost/asio/post.hpp>
#include <boost/asio/steady_timer.hpp>
#include <boost/asio/strand.hpp>

#include "drivers/arm_parser.hpp"
#include "drivers/errors.hpp"
#include "drivers/logger.hpp"
#include "drivers/serial_line.hpp"

namespace lamina::drivers {

namespace asio = boost::asio;

struct ArmDevice::Impl : std::enable_shared_from_this<Impl> {
  Impl(asio::any_io_executor executor, ArmOptions options_in, std::shared_ptr<spdlog::logger> log_in)
      : strand(asio::make_strand(executor)),
        options(std::move(options_in)),
        log(logger_or_quiet(std::move(log_in))),
        dropout_timer(strand),
        open_timer(strand),
        reconnect_timer(strand) {}

  asio::strand<asio::any_io_executor> strand;
  ArmOptions options;
  std::shared_ptr<spdlog::logger> log;
  std::shared_ptr<SerialLine> line;
  arm::StreamParser parser;
  bool want_open = false;
  bool connected = false;
  DeviceStatus status;
  Handler<void> open_waiter;
  std::function<void(const ArmSample&)> on_sample;
  Handler<void> ended;
  std::optional<double> last_t_ms;
  std::uint32_t last_buttons = 0;
  int bad_in_a_row = 0;
  asio::steady_timer dropout_timer, open_timer, reconnect_timer;

  template <class F>
  void run(F&& f) {
    asio::post(strand, [self = shared_from_this(), f = std::forward<F>(f)]() mutable { f(*self); });
  }
  template <class T>
  void later(Handler<T> h, Result<T> r) {
    asio::post(strand, [h = std::move(h), r = std::move(r)]() mutable { h(std::move(r)); });
  }

  Result<void> open_port() {
    line = SerialLine::create(strand, SerialLineOptions{options.port, options.baud}, log);
    parser.reset();
    std::weak_ptr<Impl> weak = weak_from_this();
    auto r = line->open(SerialLine::Receiver{
        [weak](const char* d, std::size_t n) {
          if (auto self = weak.lock()) self->on_bytes(d, n);
        },
        [weak](const Error& e) {
          if (auto self = weak.lock()) self->lost(e);
        }});
    return r;
  }

  void end_stream(Result<void> why) {
    dropout_timer.cancel();
    on_sample = nullptr;
    if (ended) {
      auto h = std::move(ended);
      ended = nullptr;
      h(std::move(why));
    }
  }

  void arm_dropout() {
    dropout_timer.expires_after(options.dropout);
    dropout_timer.async_wait([self = shared_from_this()](const boost::system::error_code& ec) {
      if (ec || !self->ended) return;
      self->end_stream(make_error(DeviceError::timeout, "arm dropout: no sample for " +
                                                            std::to_string(self->options.dropout.count()) + " ms"));
    });
  }

  void on_bytes(const char* data, std::size_t n) {
    const char* p = data;
    const char* end = data + n;
    while (p != end) {
      arm::Line l;
      const auto r = parser.parse(p, end, l);
      p += r.consumed;
      if (r.status == arm::ParseStatus::complete) on_line(l);
      else if (r.status == arm::ParseStatus::bad) on_bad(parser.bad_line());
    }
  }

  void first_line() {
    if (open_waiter) {
      open_timer.cancel();
      auto h = std::move(open_waiter);
      open_waiter = nullptr;
      h(Result<void>{});
    }
  }

  void on_bad(const std::string& text) {
    log->warn("arm {}: garbage line '{}'", options.port, text);
    if (++bad_in_a_row >= options.max_bad_lines && ended)
      end_stream(make_error(DeviceError::protocol, std::to_string(bad_in_a_row) +
                                                       " garbage lines in a row from the arm (last: '" + text + "')"));
  }

  void on_line(const arm::Line& l) {
    bad_in_a_row = 0;
    first_line();
    if (l.kind == arm::LineKind::message) {
      log->info("arm {}: {}", options.port, l.text);
      return;
    }
    const ArmSample& raw = l.sample;
    status.position = raw.position;
    if (!ended) {
      last_t_ms = raw.t_ms;
      last_buttons = raw.buttons;
      return;
    }
    if (last_t_ms && raw.t_ms < *last_t_ms) {
      end_stream(make_error(DeviceError::protocol, "arm timestamp went backwards: " + std::to_string(raw.t_ms) +
                                                       " ms after " + std::to_string(*last_t_ms) + " ms"));
      return;
    }
    last_t_ms = raw.t_ms;
    ArmSample event = raw;
    event.buttons = raw.buttons & ~last_buttons;  // press events
    last_buttons = raw.buttons;
    arm_dropout();
    if (on_sample) on_sample(event);
  }

  void lost(const Error& e) {
    connected = false;
    status.state = DeviceState::disconnected;
    if (open_waiter) {
      auto h = std::move(open_waiter);
      open_waiter = nullptr;
      h(e);
    }
    end_stream(e);
    schedule_reconnect();
  }

  void schedule_reconnect() {
    if (!want_open) return;
    reconnect_timer.expires_after(options.reconnect_interval);
    reconnect_timer.async_wait([self = shared_from_this()](const boost::system::error_code& ec) {
      if (ec || !self->want_open || self->connected) return;
      if (!self->open_port()) return self->schedule_reconnect();
      self->connected = true;
      self->status.state = DeviceState::idle;
      self->last_t_ms.reset();
      self->log->info("arm {}: reconnected", self->options.port);
    });
  }

  void do_open(Handler<void> done) {
    if (connected) return later<void>(std::move(done), Result<void>{});
    if (auto r = open_port(); !r) return later<void>(std::move(done), r);
    want_open = true;
    connected = true;
    status.state = DeviceState::idle;
    open_waiter = std::move(done);
    open_timer.expires_after(options.open_timeout);
    open_timer.async_wait([self = shared_from_this()](const boost::system::error_code& ec) {
      if (ec || !self->open_waiter) return;
      auto h = std::move(self->open_waiter);
      self->open_waiter = nullptr;
      self->do_close();
      h(make_error(DeviceError::timeout, "no line from the arm within " +
                                             std::to_string(self->options.open_timeout.count()) + " ms of opening"));
    });
  }

  void do_close() {
    want_open = false;
    connected = false;
    reconnect_timer.cancel();
    open_timer.cancel();
    end_stream(make_error(DeviceError::stopped, "device closed"));
    if (line) line->close();
    status.state = DeviceState::disconnected;
  }
};

ArmDevice::ArmDevice(asio::any_io_executor executor, ArmOptions options, std::shared_ptr<spdlog::logger> log)
    : impl_(std::make_shared<Impl>(std::move(executor), std::move(options), std::move(log))) {}

ArmDevice::~ArmDevice() {
  impl_->run([](Impl& i) { i.do_close(); });
}

DeviceInfo ArmDevice::info() const { return {"arm on " + impl_->options.port, MachineKind::arm}; }

void ArmDevice::open(Handler<void> done) {
  impl_->run([done = std::move(done)](Impl& i) mutable { i.do_open(std::move(done)); });
}

void ArmDevice::close() {
  impl_->run([](Impl& i) { i.do_close(); });
}

namespace {
Error no_motion() { return make_error(DeviceError::unsupported, "an arm is moved by hand: it takes no motion commands"); }
}  // namespace

void ArmDevice::home(Handler<Vec3> done) {
  impl_->run([done = std::move(done)](Impl& i) mutable { i.later<Vec3>(std::move(done), no_motion()); });
}
void ArmDevice::move_to(Vec3, double, Handler<Vec3> done) {
  impl_->run([done = std::move(done)](Impl& i) mutable { i.later<Vec3>(std::move(done), no_motion()); });
}
void ArmDevice::probe(Vec3, double, Handler<ProbeOutcome> done) {
  impl_->run([done = std::move(done)](Impl& i) mutable { i.later<ProbeOutcome>(std::move(done), no_motion()); });
}
void ArmDevice::query_status(Handler<DeviceStatus> done) {
  impl_->run([done = std::move(done)](Impl& i) mutable {
    DeviceStatus s = i.status;
    if (i.connected && i.ended) s.state = DeviceState::moving;
    i.later<DeviceStatus>(std::move(done), s);
  });
}
void ArmDevice::stop() { stop_stream(); }
void ArmDevice::clear_alarm(Handler<void> done) {
  impl_->run([done = std::move(done)](Impl& i) mutable { i.later<void>(std::move(done), Result<void>{}); });
}

void ArmDevice::start_stream(std::function<void(const ArmSample&)> on_sample, Handler<void> ended) {
  impl_->run([on_sample = std::move(on_sample), ended = std::move(ended)](Impl& i) mutable {
    if (!i.connected)
      return i.later<void>(std::move(ended), make_error(DeviceError::disconnected, "arm on " + i.options.port + " is not connected"));
    if (i.ended) return i.later<void>(std::move(ended), make_error(DeviceError::busy, "a stream is already running"));
    i.on_sample = std::move(on_sample);
    i.ended = std::move(ended);
    i.line->async_write("\r\n");  // lamina-sim's operator starts on it; a real arm ignores it
    i.arm_dropout();
  });
}

void ArmDevice::stop_stream() {
  impl_->run([](Impl& i) { i.end_stream(Result<void>{}); });
}

}  // namespace lamina::drivers
