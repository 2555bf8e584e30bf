#include "drivers/grbl_device.hpp"

#include <cmath>
#include <cstdio>
#include <deque>
#include <optional>

#include <boost/asio/post.hpp>
#include <boost/asio/steady_timer.hpp>
#include <boost/asio/strand.hpp>

#include "drivers/errors.hpp"
#include "drivers/grbl_parser.hpp"
#include "drivers/logger.hpp"
#include "drivers/serial_line.hpp"

namespace lamina::drivers {

namespace asio = boost::asio;
using std::chrono::milliseconds;

namespace {

std::string coordinates(const Vec3& p) {
  char b[128];
  std::snprintf(b, sizeof b, "X%.4f Y%.4f Z%.4f", p.x, p.y, p.z);
  return b;
}

double distance(const Vec3& a, const Vec3& b) {
  return std::sqrt((a.x - b.x) * (a.x - b.x) + (a.y - b.y) * (a.y - b.y) + (a.z - b.z) * (a.z - b.z));
}

Error grbl_error(int code) {
  const char* meaning = grbl::grbl_error_meaning(code);
  const std::string text = "GRBL error:" + std::to_string(code) + (meaning ? std::string(" (") + meaning + ")" : "");
  return make_error(code == 9 ? DeviceError::alarm : DeviceError::rejected, text);
}

Error grbl_alarm(int code) {
  const char* meaning = grbl::grbl_alarm_meaning(code);
  const std::string text = "GRBL ALARM:" + std::to_string(code) + (meaning ? std::string(" (") + meaning + ")" : "");
  return make_error(code == 4 ? DeviceError::probe_in_contact : DeviceError::alarm, text);
}

}  // namespace

struct GrblDevice::Impl : std::enable_shared_from_this<Impl> {
  Impl(asio::any_io_executor executor, GrblOptions options_in, std::shared_ptr<spdlog::logger> log_in)
      : strand(asio::make_strand(executor)),
        options(std::move(options_in)),
        log(logger_or_quiet(std::move(log_in))),
        txn_timer(strand),
        poll_timer(strand),
        banner_timer(strand),
        status_timer(strand),
        reconnect_timer(strand) {}

  enum class Link { closed, connecting, ready, resetting, down };

  struct TxnResult {
    std::optional<grbl::Message> probe;
  };
  struct Txn {
    std::uint64_t id = 0;
    int acks_left = 0;
    std::optional<grbl::Message> probe;
    Handler<TxnResult> done;
    milliseconds timeout{0};
    bool motion = false;
  };

  asio::strand<asio::any_io_executor> strand;
  GrblOptions options;
  std::shared_ptr<spdlog::logger> log;
  std::shared_ptr<SerialLine> line;
  grbl::ReplyParser parser;
  Link link = Link::closed;
  bool want_open = false;
  DeviceStatus status;
  bool stopping = false;       ///< our own reset is in progress: ALARM:3 from it is expected
  bool held = false;
  bool draining = false;       ///< dropping stale input before the start-up reset
  std::optional<std::chrono::steady_clock::time_point> garbage_logged;  ///< when garbage was last logged
  std::size_t garbage_unlogged = 0;  ///< bad lines since, not logged

  std::deque<std::pair<std::string, std::uint64_t>> to_send;
  std::deque<std::pair<std::size_t, std::uint64_t>> inflight;
  std::size_t inflight_bytes = 0;
  std::uint64_t next_txn = 1;
  std::optional<Txn> txn;
  bool motion_busy = false;    ///< a Device motion operation is pending

  std::vector<Handler<grbl::StatusReport>> status_waiters;
  Handler<void> banner_waiter;
  asio::steady_timer txn_timer, poll_timer, banner_timer, status_timer, reconnect_timer;

  template <class F>
  void run(F&& f) {
    asio::post(strand, [self = shared_from_this(), f = std::forward<F>(f)]() mutable { f(*self); });
  }
  template <class T>
  void later(Handler<T> h, Result<T> r) {
    asio::post(strand, [h = std::move(h), r = std::move(r)]() mutable { h(std::move(r)); });
  }
  /// Every error a caller gets names the device, as the Modbus driver's do:
  /// a fault the daemon reports ("no status report within 1000 ms") must say
  /// which machine. Messages that already name the port are left alone.
  template <class T>
  Handler<T> naming_port(Handler<T> done) const {
    return [port = options.port, done = std::move(done)](Result<T> r) mutable {
      if (r || r.error().message.find(port) != std::string::npos) return done(std::move(r));
      done(Error{r.error().code, "GRBL on " + port + ": " + r.error().message});
    };
  }

  // --- wire ---------------------------------------------------------------

  void send_realtime(char c) {
    if (line && line->is_open()) line->async_write(std::string(1, c));
  }

  void pump() {
    while (!to_send.empty() && line && line->is_open() &&
           inflight_bytes + to_send.front().first.size() <= grbl::k_rx_buffer_size) {
      auto [text, id] = std::move(to_send.front());
      to_send.pop_front();
      inflight.emplace_back(text.size(), id);
      inflight_bytes += text.size();
      line->async_write(std::move(text));
    }
  }

  /// Send lines as one transaction: done when each has its "ok", or at the
  /// first error, alarm, garbage, timeout or loss of the link.
  void transact(const std::vector<std::string>& lines, milliseconds timeout, bool motion, Handler<TxnResult> done) {
    Txn t;
    t.id = next_txn++;
    t.acks_left = static_cast<int>(lines.size());
    t.done = std::move(done);
    t.timeout = timeout;
    t.motion = motion;
    txn = std::move(t);
    for (const auto& l : lines) to_send.emplace_back(l + "\n", txn->id);
    arm_txn_timer(timeout);
    if (motion) poll();
    pump();
  }

  void arm_txn_timer(milliseconds timeout) {
    txn_timer.expires_after(timeout);
    const auto id = txn ? txn->id : 0;
    txn_timer.async_wait([self = shared_from_this(), id, timeout](const boost::system::error_code& ec) {
      if (ec || !self->txn || self->txn->id != id) return;
      self->complete_txn(make_error(DeviceError::timeout, "GRBL did not answer within " +
                                                             std::to_string(timeout.count()) + " ms"));
      self->resync("timeout");
    });
  }

  void complete_txn(Result<TxnResult> result) {
    if (!txn) return;
    auto done = std::move(txn->done);
    txn.reset();
    txn_timer.cancel();
    poll_timer.cancel();
    held = false;
    if (done) done(std::move(result));
  }

  void poll() {
    poll_timer.expires_after(options.status_poll);
    poll_timer.async_wait([self = shared_from_this()](const boost::system::error_code& ec) {
      if (ec || !self->txn || !self->txn->motion) return;
      self->send_realtime('?');
      self->poll();
    });
  }

  void on_bytes(const char* data, std::size_t n) {
    if (draining) return;
    const char* p = data;
    const char* end = data + n;
    while (p != end) {
      grbl::Message m;
      const auto r = parser.parse(p, end, m);
      p += r.consumed;
      if (r.status == grbl::ParseStatus::complete) on_message(m);
      else if (r.status == grbl::ParseStatus::bad) on_garbage(parser.bad_line());
    }
  }

  void on_garbage(const std::string& text) {
    // A wrong baud rate, or a device that is not GRBL, sends thousands of bad
    // lines a second (400,000 log lines in a 3 s handshake): one a second is
    // shown, with the count of those that were not.
    const auto now = std::chrono::steady_clock::now();
    if (garbage_logged && now - *garbage_logged < std::chrono::seconds(1)) {
      ++garbage_unlogged;
    } else {
      if (garbage_unlogged > 0)
        log->warn("grbl {}: garbage on the line: '{}' (and {} more bad lines not shown)", options.port, text,
                  garbage_unlogged);
      else
        log->warn("grbl {}: garbage on the line: '{}'", options.port, text);
      garbage_logged = now;
      garbage_unlogged = 0;
    }
    if (txn) {
      complete_txn(make_error(DeviceError::protocol, "garbage on the line from GRBL: '" + text + "'"));
      resync("garbage");
    }
  }

  void update_status(const grbl::StatusReport& s) {
    if (s.has_machine_position) status.position = s.machine_position;
    switch (s.state) {
      case grbl::MachineState::idle: case grbl::MachineState::check: case grbl::MachineState::sleep:
        status.state = DeviceState::idle;
        status.alarm_code = 0;
        break;
      case grbl::MachineState::run: case grbl::MachineState::jog:
        status.state = status.state == DeviceState::probing ? DeviceState::probing : DeviceState::moving;
        break;
      case grbl::MachineState::hold: case grbl::MachineState::door: status.state = DeviceState::hold; break;
      case grbl::MachineState::alarm: status.state = DeviceState::alarm; break;
      case grbl::MachineState::home: status.state = DeviceState::homing; break;
    }
  }

  void on_message(const grbl::Message& m) {
    using grbl::MessageKind;
    switch (m.kind) {
      case MessageKind::ok:
      case MessageKind::error: {
        if (inflight.empty()) {
          log->warn("grbl {}: an unexpected '{}' (nothing in flight)", options.port, m.kind == MessageKind::ok ? "ok" : "error");
          return;
        }
        const auto [size, id] = inflight.front();
        inflight.pop_front();
        inflight_bytes -= size;
        if (txn && txn->id == id) {
          if (m.kind == MessageKind::error) complete_txn(grbl_error(m.code));
          else if (--txn->acks_left == 0) complete_txn(TxnResult{txn->probe});
        }
        pump();
        return;
      }
      case MessageKind::probe:
        if (txn) txn->probe = m;
        return;
      case MessageKind::status: {
        update_status(m.status);
        auto waiters = std::move(status_waiters);
        status_waiters.clear();
        status_timer.cancel();
        for (auto& w : waiters) w(m.status);
        return;
      }
      case MessageKind::alarm: {
        status.state = DeviceState::alarm;
        status.alarm_code = m.code;
        const char* meaning = grbl::grbl_alarm_meaning(m.code);
        status.detail = meaning ? meaning : "unknown alarm";
        if (m.code == 1 || m.code == 3 || m.code >= 6) status.homed = false;  // position may be lost
        if (stopping && m.code == 3) return;  // our own reset
        log->warn("grbl {}: ALARM:{} {}", options.port, m.code, status.detail);
        if (txn) complete_txn(grbl_alarm(m.code));
        return;
      }
      case MessageKind::feedback:
        if (m.text.find("to unlock") != std::string::npos) status.state = DeviceState::alarm;
        log->debug("grbl {}: [MSG:{}]", options.port, m.text);
        return;
      case MessageKind::banner: {
        // GRBL flushed its buffers: nothing in flight will be answered.
        inflight.clear();
        inflight_bytes = 0;
        to_send.clear();
        if (banner_waiter) {
          auto w = std::move(banner_waiter);
          banner_waiter = nullptr;
          banner_timer.cancel();
          w(Result<void>{});
          return;
        }
        log->warn("grbl {}: GRBL reset on its own", options.port);
        if (txn) complete_txn(make_error(DeviceError::disconnected, "GRBL reset on its own (power cycle or reset button)"));
        if (link == Link::ready) {
          link = Link::resetting;
          after_banner([self = shared_from_this()](Result<void> r) { self->finish_recovery(std::move(r)); });
        }
        return;
      }
      case MessageKind::setting:
      case MessageKind::info:
        return;
    }
  }

  void link_lost(const Error& e) {
    if (link == Link::closed) return;
    log->warn("grbl {}: link lost: {}", options.port, e.message);
    link = Link::down;
    status.state = DeviceState::disconnected;
    inflight.clear();
    inflight_bytes = 0;
    to_send.clear();
    complete_txn(make_error(DeviceError::disconnected, e.message));
    fail_waiters(make_error(DeviceError::disconnected, e.message));
    schedule_reconnect();
  }

  void fail_waiters(const Error& e) {
    auto waiters = std::move(status_waiters);
    status_waiters.clear();
    for (auto& w : waiters) w(e);
    if (banner_waiter) {
      auto w = std::move(banner_waiter);
      banner_waiter = nullptr;
      w(e);
    }
  }

  // --- handshake / recovery -----------------------------------------------

  Result<void> open_port() {
    line = SerialLine::create(strand, SerialLineOptions{options.port, options.baud}, log);
    parser.reset();
    std::weak_ptr<Impl> weak = weak_from_this();
    return line->open(SerialLine::Receiver{
        [weak](const char* d, std::size_t n) {
          if (auto self = weak.lock()) self->on_bytes(d, n);
        },
        [weak](const Error& e) {
          if (auto self = weak.lock()) self->link_lost(e);
        }});
  }

  /// Send ^X (again every second) until the banner arrives or the handshake times out.
  void reset_and_wait(Handler<void> done) {
    inflight.clear();
    inflight_bytes = 0;
    to_send.clear();
    parser.reset();
    send_realtime(0x18);
    const auto deadline = std::chrono::steady_clock::now() + options.handshake_timeout;
    banner_waiter = std::move(done);
    resend_reset(deadline);
  }

  void resend_reset(std::chrono::steady_clock::time_point deadline) {
    const auto now = std::chrono::steady_clock::now();
    if (now >= deadline) {
      if (banner_waiter) {
        auto w = std::move(banner_waiter);
        banner_waiter = nullptr;
        w(make_error(DeviceError::timeout, "no GRBL banner within " + std::to_string(options.handshake_timeout.count()) +
                                               " ms after a reset; is this a GRBL 1.1 device?"));
      }
      return;
    }
    banner_timer.expires_after(std::min<std::chrono::steady_clock::duration>(milliseconds(1000), deadline - now));
    banner_timer.async_wait([self = shared_from_this(), deadline](const boost::system::error_code& ec) {
      if (ec || !self->banner_waiter) return;
      if (std::chrono::steady_clock::now() < deadline) self->send_realtime(0x18);
      self->resend_reset(deadline);
    });
  }

  /// After a banner: G21 G90; on the alarm lock, $X when allowed.
  void after_banner(Handler<void> done) {
    transact({"G21 G90"}, options.reply_timeout, false, [self = shared_from_this(), done](Result<TxnResult> r) {
      if (r) {
        if (self->status.state == DeviceState::alarm) self->status.state = DeviceState::idle;
        return done(Result<void>{});
      }
      if (r.error().code != DeviceError::alarm) return done(r.error());
      self->status.state = DeviceState::alarm;
      if (!self->options.allow_unlock) {
        self->log->info("grbl {}: alarm lock at start-up; home() to clear it", self->options.port);
        return done(Result<void>{});
      }
      self->unlock(done);
    });
  }

  void unlock(Handler<void> done) {
    transact({"$X"}, options.reply_timeout, false, [self = shared_from_this(), done](Result<TxnResult> r) {
      if (!r) return done(r.error());
      self->status.state = DeviceState::idle;
      self->status.alarm_code = 0;
      self->status.detail.clear();
      self->transact({"G21 G90"}, self->options.reply_timeout, false, [done](Result<TxnResult> r2) {
        if (!r2) return done(r2.error());
        done(Result<void>{});
      });
    });
  }

  void handshake(Handler<void> done) {
    link = Link::connecting;
    // Whatever the port held before we opened it (a power-on banner, old
    // replies) is stale: read and drop it for a moment, then reset.
    draining = true;
    banner_timer.expires_after(milliseconds(100));
    banner_timer.async_wait([self = shared_from_this(), done](const boost::system::error_code& ec) {
      self->draining = false;
      if (ec) return done(make_error(DeviceError::stopped, "handshake cancelled"));
      self->reset_and_wait([self, done](Result<void> r) {
        if (!r) return done(r);
        self->status.state = DeviceState::idle;
        self->after_banner(done);
      });
    });
  }

  void finish_recovery(Result<void> r) {
    stopping = false;
    if (link == Link::closed) return;
    if (r) {
      link = Link::ready;
      log->info("grbl {}: ready", options.port);
      return;
    }
    log->warn("grbl {}: recovery failed: {}; retrying", options.port, r.error().message);
    if (r.error().code == DeviceError::disconnected) return;  // link_lost() reconnects
    link = Link::down;
    status.state = DeviceState::disconnected;
    schedule_reconnect();
  }

  /// Back to a known state after a timeout or garbage: feed hold, soft reset,
  /// banner, start-up commands.
  void resync(const char* why) {
    if (link != Link::ready) return;
    log->info("grbl {}: resynchronising after {}", options.port, why);
    recover(true);
  }

  void recover(bool hold_first) {
    link = Link::resetting;
    stopping = true;
    auto do_reset = [self = shared_from_this()] {
      self->reset_and_wait([self](Result<void> r) {
        if (!r) return self->finish_recovery(std::move(r));
        self->status.state = DeviceState::idle;
        self->after_banner([self](Result<void> r2) { self->finish_recovery(std::move(r2)); });
      });
    };
    if (!hold_first) return do_reset();
    send_realtime('!');
    // Let the machine decelerate to a hold so the reset keeps its position.
    banner_timer.expires_after(milliseconds(100));
    banner_timer.async_wait([do_reset](const boost::system::error_code& ec) {
      if (!ec) do_reset();
    });
  }

  void schedule_reconnect() {
    if (!want_open) return;
    reconnect_timer.expires_after(options.reconnect_interval);
    reconnect_timer.async_wait([self = shared_from_this()](const boost::system::error_code& ec) {
      if (ec || !self->want_open || self->link != Link::down) return;
      if (!self->line || !self->line->is_open()) {
        if (!self->open_port()) return self->schedule_reconnect();
      }
      self->handshake([self](Result<void> r) {
        if (r) {
          self->link = Link::ready;
          self->log->info("grbl {}: reconnected", self->options.port);
          return;
        }
        self->link = Link::down;
        self->status.state = DeviceState::disconnected;
        if (r.error().code != DeviceError::disconnected) self->schedule_reconnect();
      });
    });
  }

  // --- operations -----------------------------------------------------------

  std::optional<Error> not_ready() const {
    switch (link) {
      case Link::ready: return std::nullopt;
      case Link::closed: return make_error(DeviceError::not_open, "GRBL on " + options.port + " is not open");
      case Link::resetting: return make_error(DeviceError::busy, "GRBL on " + options.port + " is resynchronising; retry shortly");
      case Link::connecting:
      case Link::down: break;
    }
    return make_error(DeviceError::disconnected, "GRBL on " + options.port + " is disconnected; reconnecting");
  }

  std::optional<Error> motion_precondition() const {
    if (auto e = not_ready()) return e;
    if (motion_busy) return make_error(DeviceError::busy, "another motion is in progress");
    return std::nullopt;
  }

  milliseconds motion_timeout(const Vec3& target, double feed) const {
    const double mm = distance(status.position, target);
    const double seconds = mm / std::max(feed, 1.0) * 60.0;
    return milliseconds(static_cast<long long>(2000 * seconds)) + options.motion_margin;
  }

  void wait_status(milliseconds timeout, Handler<grbl::StatusReport> done) {
    status_waiters.push_back(std::move(done));
    send_realtime('?');
    status_timer.expires_after(timeout);
    status_timer.async_wait([self = shared_from_this(), timeout](const boost::system::error_code& ec) {
      if (ec) return;
      auto waiters = std::move(self->status_waiters);
      self->status_waiters.clear();
      for (auto& w : waiters)
        w(make_error(DeviceError::timeout, "no status report within " + std::to_string(timeout.count()) + " ms"));
    });
  }

  /// After motion: read the position the machine reports.
  void finish_motion(Handler<Vec3> done) {
    wait_status(options.reply_timeout, [self = shared_from_this(), done](Result<grbl::StatusReport> r) {
      self->motion_busy = false;
      if (!r) return done(r.error());
      done(r->machine_position);
    });
  }

  void do_home(Handler<Vec3> done) {
    if (auto e = motion_precondition()) return done(*e);
    motion_busy = true;
    status.state = DeviceState::homing;
    transact({"$H"}, options.homing_timeout, true, [self = shared_from_this(), done](Result<TxnResult> r) {
      if (!r) {
        self->motion_busy = false;
        return done(r.error());
      }
      self->status.homed = true;
      self->status.state = DeviceState::idle;
      self->status.alarm_code = 0;
      self->finish_motion(done);
    });
  }

  void do_move(Vec3 target, double feed, Handler<Vec3> done) {
    if (auto e = options.envelope.check(target); !e) return done(e.error());
    if (auto e = motion_precondition()) return done(*e);
    motion_busy = true;
    status.state = DeviceState::moving;
    char f[48] = "";
    if (feed > 0) std::snprintf(f, sizeof f, " F%.1f", feed);
    const std::string move = (feed > 0 ? "G1 " : "G0 ") + coordinates(target) + f;
    const auto timeout = motion_timeout(target, feed > 0 ? feed : options.rapid_feed_mm_per_min);
    transact({move, "G4 P0"}, timeout, true, [self = shared_from_this(), done](Result<TxnResult> r) {
      if (!r) {
        self->motion_busy = false;
        return done(r.error());
      }
      self->status.state = DeviceState::idle;
      self->finish_motion(done);
    });
  }

  void do_probe(Vec3 target, double feed, Handler<ProbeOutcome> done) {
    if (auto e = options.envelope.check(target); !e) return done(e.error());
    if (auto e = motion_precondition()) return done(*e);
    if (!(feed > 0)) return done(make_error(DeviceError::rejected, "a probe move needs a positive feed"));
    motion_busy = true;
    status.state = DeviceState::probing;
    char f[48];
    std::snprintf(f, sizeof f, " F%.1f", feed);
    transact({"G38.3 " + coordinates(target) + f}, motion_timeout(target, feed), true,
             [self = shared_from_this(), done](Result<TxnResult> r) {
               self->motion_busy = false;
               if (!r) return done(r.error());
               if (!r->probe) return done(make_error(DeviceError::protocol, "GRBL answered ok to G38.3 without a [PRB] report"));
               self->status.state = DeviceState::idle;
               self->status.position = r->probe->probe_position;
               done(ProbeOutcome{r->probe->probe_success, r->probe->probe_position});
             });
  }

  void do_stop() {
    if (txn && txn->motion) complete_txn(make_error(DeviceError::stopped, "stopped"));
    motion_busy = false;
    if (link == Link::ready || link == Link::resetting) recover(true);
  }

  void do_clear_alarm(Handler<void> done) {
    if (auto e = not_ready()) return done(*e);
    if (motion_busy) return done(make_error(DeviceError::busy, "a motion is in progress"));
    link = Link::resetting;
    stopping = true;
    reset_and_wait([self = shared_from_this(), done](Result<void> r) {
      self->stopping = false;
      if (!r) {
        self->finish_recovery(r);
        return done(r);
      }
      self->unlock([self, done](Result<void> r2) {
        self->finish_recovery(r2);
        done(r2);
      });
    });
  }

  void do_close() {
    want_open = false;
    link = Link::closed;
    const auto e = make_error(DeviceError::stopped, "device closed");
    complete_txn(e);
    fail_waiters(e);
    motion_busy = false;
    reconnect_timer.cancel();
    banner_timer.cancel();
    status_timer.cancel();
    if (line) line->close();
    status.state = DeviceState::disconnected;
  }
};

GrblDevice::GrblDevice(asio::any_io_executor executor, GrblOptions options, std::shared_ptr<spdlog::logger> log)
    : impl_(std::make_shared<Impl>(std::move(executor), std::move(options), std::move(log))) {}

GrblDevice::~GrblDevice() {
  // Close on the strand and let pending completions drain there; the Impl
  // lives on in the handlers that still hold it.
  impl_->run([](Impl& i) { i.do_close(); });
}

DeviceInfo GrblDevice::info() const { return {"grbl 1.1 on " + impl_->options.port, MachineKind::table}; }

void GrblDevice::open(Handler<void> done) {
  impl_->run([done = impl_->naming_port(std::move(done))](Impl& i) mutable {
    if (i.link != Impl::Link::closed) return i.later<void>(std::move(done), Result<void>{});
    if (auto r = i.open_port(); !r) return i.later<void>(std::move(done), r);
    i.want_open = true;
    i.handshake([&i, done = std::move(done)](Result<void> r) {
      if (!r) {
        i.want_open = false;
        i.link = Impl::Link::closed;
        if (i.line) i.line->close();
        i.status.state = DeviceState::disconnected;
        return done(r);
      }
      i.link = Impl::Link::ready;
      done(Result<void>{});
    });
  });
}

void GrblDevice::close() {
  impl_->run([](Impl& i) { i.do_close(); });
}

void GrblDevice::home(Handler<Vec3> done) {
  impl_->run([done = impl_->naming_port(std::move(done))](Impl& i) mutable { i.do_home(std::move(done)); });
}

void GrblDevice::move_to(Vec3 target, double feed, Handler<Vec3> done) {
  impl_->run([target, feed, done = impl_->naming_port(std::move(done))](Impl& i) mutable {
    i.do_move(target, feed, std::move(done));
  });
}

void GrblDevice::probe(Vec3 target, double feed, Handler<ProbeOutcome> done) {
  impl_->run([target, feed, done = impl_->naming_port(std::move(done))](Impl& i) mutable {
    i.do_probe(target, feed, std::move(done));
  });
}

void GrblDevice::query_status(Handler<DeviceStatus> done) {
  impl_->run([done = impl_->naming_port(std::move(done))](Impl& i) mutable {
    if (i.link != Impl::Link::ready) {
      DeviceStatus s = i.status;
      s.state = DeviceState::disconnected;
      if (i.link == Impl::Link::resetting) s.detail = "resynchronising after a fault or stop";
      else if (i.link != Impl::Link::closed) s.detail = "link down; reconnecting";
      return i.later<DeviceStatus>(std::move(done), s);
    }
    if (i.motion_busy) return i.later<DeviceStatus>(std::move(done), i.status);
    i.wait_status(i.options.reply_timeout, [&i, done = std::move(done)](Result<grbl::StatusReport> r) {
      if (!r) return done(r.error());
      done(i.status);
    });
  });
}

void GrblDevice::stop() {
  impl_->run([](Impl& i) { i.do_stop(); });
}

void GrblDevice::clear_alarm(Handler<void> done) {
  impl_->run([done = impl_->naming_port(std::move(done))](Impl& i) mutable { i.do_clear_alarm(std::move(done)); });
}

void GrblDevice::start_stream(std::function<void(const ArmSample&)>, Handler<void> ended) {
  impl_->run([ended = std::move(ended)](Impl& i) mutable {
    i.later<void>(std::move(ended), make_error(DeviceError::unsupported, "a GRBL table has no sample stream"));
  });
}

void GrblDevice::stop_stream() {}

void GrblDevice::feed_hold() {
  impl_->run([](Impl& i) {
    if (i.link != Impl::Link::ready) return;
    i.send_realtime('!');
    if (i.txn && i.txn->motion) {
      i.held = true;
      i.txn_timer.cancel();  // a hold may last as long as the operator wants
    }
  });
}

void GrblDevice::resume() {
  impl_->run([](Impl& i) {
    if (i.link != Impl::Link::ready) return;
    i.send_realtime('~');
    if (i.txn && i.txn->motion && i.held) {
      i.held = false;
      i.arm_txn_timer(i.txn->timeout);
    }
  });
}

}  // namespace lamina::drivers
