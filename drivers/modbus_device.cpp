#include "drivers/modbus_device.hpp"

#include <modbus/modbus.h>

#include <sys/socket.h>

#include <array>
#include <atomic>
#include <cerrno>
#include <cmath>
#include <condition_variable>
#include <deque>
#include <functional>
#include <mutex>
#include <thread>
#include <utility>
#include <vector>

#include <boost/asio/post.hpp>

#include "drivers/errors.hpp"
#include "drivers/logger.hpp"

namespace lamina::drivers {

namespace {

using Clock = std::chrono::steady_clock;

/// One read of the input block, decoded.
struct Inputs {
  std::uint16_t status = 0;
  std::uint16_t alarm_code = 0;
  std::uint16_t sequence = 0;
  Vec3 actual;
  Vec3 touch;
};

bool is_exception(int err) noexcept { return err > MODBUS_ENOBASE && err <= MODBUS_ENOBASE + 11; }

bool is_garbage(int err) noexcept {
  return err == EMBBADCRC || err == EMBBADDATA || err == EMBBADEXC || err == EMBUNKEXC || err == EMBMDATA ||
         err == EMBBADSLAVE;
}

double distance(const Vec3& a, const Vec3& b) noexcept {
  return std::sqrt((a.x - b.x) * (a.x - b.x) + (a.y - b.y) * (a.y - b.y) + (a.z - b.z) * (a.z - b.z));
}

}  // namespace

struct ModbusDevice::Impl : std::enable_shared_from_this<ModbusDevice::Impl> {
  Impl(boost::asio::any_io_executor executor, ModbusDeviceOptions options, std::shared_ptr<spdlog::logger> log)
      : executor_(std::move(executor)), options_(std::move(options)), map_(options_.map), log_(logger_or_quiet(std::move(log))) {}

  ~Impl() { free_context(); }

  // ----- worker -------------------------------------------------------------

  void start_worker() {
    worker_ = std::thread([this] { work(); });
  }

  void stop_worker() {
    {
      std::lock_guard lock(mutex_);
      exiting_ = true;
      interrupt_ = true;
    }
    wake_.notify_all();
    if (worker_.joinable()) worker_.join();
  }

  void enqueue(std::function<void()> job, bool front = false) {
    {
      std::lock_guard lock(mutex_);
      if (front) jobs_.push_front(std::move(job));
      else jobs_.push_back(std::move(job));
    }
    wake_.notify_all();
  }

  void work() {
    for (;;) {
      std::function<void()> job;
      {
        std::unique_lock lock(mutex_);
        wake_.wait(lock, [this] { return exiting_ || !jobs_.empty(); });
        if (jobs_.empty()) return;  // exiting and drained
        job = std::move(jobs_.front());
        jobs_.pop_front();
      }
      job();
    }
  }

  template <class T>
  void complete(Handler<T> done, Result<T> result) {
    boost::asio::post(executor_, [done = std::move(done), result = std::move(result)]() mutable {
      done(std::move(result));
    });
  }

  /// Sleep up to `d`; returns early (true) when stop() or close() asked.
  bool sleep_interruptible(Clock::duration d) {
    std::unique_lock lock(mutex_);
    return wake_.wait_for(lock, d, [this] { return interrupt_; });
  }

  bool interrupted() {
    std::lock_guard lock(mutex_);
    return interrupt_;
  }

  // ----- libmodbus ---------------------------------------------------------

  std::string where() const {
    if (options_.link == ModbusLink::tcp) {
      return "modbus tcp " + options_.host + ":" + std::to_string(options_.port) + " unit " + std::to_string(options_.unit);
    }
    return "modbus rtu " + options_.serial_device + " " + std::to_string(options_.baud) + " " +
           std::to_string(options_.data_bits) + options_.parity + std::to_string(options_.stop_bits) + " unit " +
           std::to_string(options_.unit);
  }

  void free_context() noexcept {
    if (ctx_ != nullptr) {
      if (connected_) modbus_close(ctx_);
      modbus_free(ctx_);
      ctx_ = nullptr;
    }
    connected_ = false;
  }

  Result<void> make_context() {
    if (ctx_ != nullptr) return {};
    if (options_.link == ModbusLink::tcp) {
      ctx_ = modbus_new_tcp(options_.host.c_str(), options_.port);
    } else {
      ctx_ = modbus_new_rtu(options_.serial_device.c_str(), options_.baud, options_.parity, options_.data_bits,
                            options_.stop_bits);
    }
    if (ctx_ == nullptr) {
      return make_error(DeviceError::rejected, where() + ": bad link settings: " + modbus_strerror(errno));
    }
    modbus_set_error_recovery(ctx_, MODBUS_ERROR_RECOVERY_NONE);
    if (modbus_set_slave(ctx_, options_.unit) != 0) {
      return make_error(DeviceError::rejected, where() + ": bad unit id " + std::to_string(options_.unit));
    }
    const auto us = std::chrono::duration_cast<std::chrono::microseconds>(options_.response_timeout).count();
    modbus_set_response_timeout(ctx_, static_cast<std::uint32_t>(us / 1000000), static_cast<std::uint32_t>(us % 1000000));
    // Gap allowed inside one frame; a pty or a socket delivers a frame at once.
    modbus_set_byte_timeout(ctx_, 0, 100000);
    return {};
  }

  Result<void> connect() {
    if (auto r = make_context(); !r) return r;
    if (connected_) return {};
    if (modbus_connect(ctx_) != 0) {
      const int err = errno;
      return make_error(DeviceError::disconnected, where() + ": cannot connect: " + modbus_strerror(err) +
                                                       "; check that the device is on and the link is right");
    }
    connected_ = true;
    log_->debug("{}: connected", where());
    return {};
  }

  void drop_link() {
    if (ctx_ != nullptr && connected_) modbus_close(ctx_);
    connected_ = false;
  }

  /// Throw away what the link holds after a timeout (a late reply may be on
  /// its way) or a bad reply. On RTU, modbus_flush is one tcflush. On TCP it
  /// reads until the socket is empty, which never happens when the peer
  /// floods the line: read at most 64 KiB and, after a bad reply or if more
  /// is waiting, reconnect, since a TCP stream out of step with its frames
  /// cannot be trusted again.
  void discard_pending(bool bad_reply) {
    if (options_.link != ModbusLink::tcp) {
      modbus_flush(ctx_);
      return;
    }
    if (bad_reply) {
      drop_link();
      return;
    }
    const int fd = modbus_get_socket(ctx_);
    std::array<char, 4096> buffer{};
    for (int i = 0; i < 16; ++i) {
      const ssize_t n = ::recv(fd, buffer.data(), buffer.size(), MSG_DONTWAIT);
      if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) return;
      if (n < 0 && errno == EINTR) continue;
      if (n <= 0) break;
    }
    drop_link();
  }

  /// One exchange `call(ctx)` (a libmodbus request), with timeouts, retries,
  /// backoff and reconnection. `stop_aware`: give up early on stop()/close().
  Result<void> exchange(const std::string& what, const std::function<int(modbus_t*)>& call, bool stop_aware = true,
                        int retries = -1) {
    if (retries < 0) retries = options_.retries;
    auto backoff = options_.retry_backoff;
    Error last = make_error(DeviceError::io, what + ": not attempted");
    bool timed_out = false;  // a reply that comes after a timeout is a late one, not garbage
    for (int attempt = 0; attempt <= retries; ++attempt) {
      if (attempt > 0) {
        if (stop_aware && sleep_interruptible(backoff)) break;
        if (!stop_aware) std::this_thread::sleep_for(backoff);
        backoff *= 2;
      }
      if (auto c = connect(); !c) {
        last = c.error();
        continue;
      }
      if (call(ctx_) >= 0) return {};
      const int err = errno;
      if (is_exception(err)) {
        const int code = err - MODBUS_ENOBASE;
        return make_error(DeviceError::modbus_exception,
                          where() + ": " + what + ": the device answered with Modbus exception " + std::to_string(code) +
                              " (" + modbus_exception_name(code) + ")");
      }
      if (err == ETIMEDOUT) {
        last = make_error(DeviceError::timeout, where() + ": " + what + ": no answer within " +
                                                    std::to_string(options_.response_timeout.count()) + " ms (" +
                                                    std::to_string(attempt + 1) + " attempts); check cable, power and unit id");
        timed_out = true;
        discard_pending(false);
      } else if (is_garbage(err)) {
        if (timed_out) {
          last = make_error(DeviceError::timeout, where() + ": " + what + ": replies come later than " +
                                                      std::to_string(options_.response_timeout.count()) +
                                                      " ms (a late answer to an earlier request arrived); check the link load");
        } else {
          last = make_error(DeviceError::protocol,
                            where() + ": " + what + ": bad reply: " + modbus_strerror(err) +
                                (options_.link == ModbusLink::tcp ? "; check host, port and unit id (is it a Modbus TCP server?)"
                                                                  : "; check baud rate, parity and unit id"));
        }
        discard_pending(true);
      } else {
        last = make_error(DeviceError::disconnected, where() + ": " + what + ": link lost: " + modbus_strerror(err));
        drop_link();
      }
      log_->debug("{}", last.message);
    }
    return last;
  }

  Result<Inputs> read_inputs(bool stop_aware = true) {
    const int begin = map_.input_begin();
    const int count = map_.input_end() - begin;
    std::vector<std::uint16_t> regs(static_cast<std::size_t>(count));
    auto r = exchange("read status", [&](modbus_t* ctx) { return modbus_read_input_registers(ctx, begin, count, regs.data()); },
                      stop_aware);
    if (!r) return r.error();
    auto at = [&](int address) { return &regs[static_cast<std::size_t>(address - begin)]; };
    Inputs in;
    in.status = *at(map_.status);
    in.alarm_code = *at(map_.alarm_code);
    in.sequence = *at(map_.sequence);
    in.actual = {decode_coordinate(map_, at(map_.actual_x)), decode_coordinate(map_, at(map_.actual_y)),
                 decode_coordinate(map_, at(map_.actual_z))};
    in.touch = {decode_coordinate(map_, at(map_.touch_x)), decode_coordinate(map_, at(map_.touch_y)),
                decode_coordinate(map_, at(map_.touch_z))};
    remember(in);
    return in;
  }

  Result<void> write_command(std::uint16_t command, const std::string& what, bool stop_aware = true, int retries = -1) {
    return exchange(what, [&](modbus_t* ctx) { return modbus_write_register(ctx, map_.command, command); }, stop_aware,
                    retries);
  }

  /// Writes a motion command (go, home) so that it is taken once. Unlike a
  /// read or a target write it is not idempotent: when its reply is lost or
  /// damaged the table may have taken it all the same, and even finished the
  /// motion, so a blind retry would start it again (a probe from where it
  /// touched: in contact). Before writing it again the status is read: a new
  /// sequence number, "moving" or an alarm means it was taken.
  Result<void> send_motion_command(std::uint16_t command, const std::string& what, std::uint16_t sequence0) {
    auto backoff = options_.retry_backoff;
    auto last = write_command(command, what, true, 0);
    for (int attempt = 1; attempt <= options_.retries && !last; ++attempt) {
      if (last.error().code == make_error_code(DeviceError::modbus_exception)) return last;
      if (sleep_interruptible(backoff)) return last;
      backoff *= 2;
      auto in = read_inputs();
      if (!in) return in.error();
      if (in->sequence != sequence0 || bit(*in, map_.bit_moving) || bit(*in, map_.bit_alarm)) {
        log_->debug("{}: {}: taken although its reply was lost", where(), what);
        return {};
      }
      last = write_command(command, what, true, 0);
    }
    return last;
  }

  bool bit(const Inputs& in, int b) const noexcept { return (in.status >> b) & 1u; }

  DeviceStatus to_status(const Inputs& in, DeviceState motion_state) const {
    DeviceStatus s;
    s.position = in.actual;
    s.homed = bit(in, map_.bit_homed);
    s.alarm_code = bit(in, map_.bit_alarm) ? in.alarm_code : 0;
    if (bit(in, map_.bit_alarm)) {
      s.state = DeviceState::alarm;
      s.detail = "alarm " + std::to_string(in.alarm_code) + ": " + to_string(static_cast<ModbusAlarm>(in.alarm_code));
    } else if (bit(in, map_.bit_moving)) {
      s.state = motion_state;
    } else {
      s.state = DeviceState::idle;
    }
    return s;
  }

  void remember(const Inputs& in) {
    std::lock_guard lock(mutex_);
    last_inputs_ = in;
    have_inputs_ = true;
  }

  Error alarm_error(const Inputs& in) const {
    const auto alarm = static_cast<ModbusAlarm>(in.alarm_code);
    const std::string text = where() + ": alarm " + std::to_string(in.alarm_code) + " (" + to_string(alarm) +
                             "); remove the cause and clear the alarm";
    switch (alarm) {
      case ModbusAlarm::probe_in_contact: return make_error(DeviceError::probe_in_contact, text);
      case ModbusAlarm::not_homed: return make_error(DeviceError::not_homed, text);
      case ModbusAlarm::outside_envelope: return make_error(DeviceError::outside_envelope, text);
      default: return make_error(DeviceError::alarm, text);
    }
  }

  // ----- operations (worker thread) -----------------------------------------

  Result<void> do_open() {
    if (auto valid = map_.validate(); !valid) return valid;
    {
      std::lock_guard lock(mutex_);
      interrupt_ = false;
      closing_ = false;
    }
    auto in = read_inputs(false);
    if (!in) {
      drop_link();
      return in.error();
    }
    opened_ = true;
    log_->info("{}: open, status 0x{:04x}, sequence {}", where(), in->status, in->sequence);
    return {};
  }

  void do_close() {
    if (opened_) log_->info("{}: closed", where());
    opened_ = false;
    free_context();
  }

  enum class Kind { move, probe, home };

  struct MotionEnd {
    Inputs inputs;  ///< the first read that showed the new sequence number
  };

  /// The command/status/sequence cycle shared by home, move and probe.
  Result<MotionEnd> do_motion(Kind kind, Vec3 target, double feed) {
    if (!opened_) return make_error(DeviceError::not_open, where() + ": open the device first");
    {
      std::lock_guard lock(mutex_);
      if (interrupt_) {
        interrupt_ = false;
        if (closing_) return make_error(DeviceError::stopped, where() + ": closed");
      }
    }
    std::vector<std::uint16_t> block;
    std::uint16_t feed_value = 0;
    if (kind != Kind::home) {
      // Checked again here (the public call checked first): nothing outside
      // the envelope is ever written.
      if (auto inside = options_.envelope.check(target); !inside) return inside.error();
      auto f = encode_feed(map_, feed);
      if (!f) return f.error();
      feed_value = *f;
    }

    auto before = read_inputs();
    if (!before) return before.error();
    if (bit(*before, map_.bit_alarm)) return alarm_error(*before);
    if (bit(*before, map_.bit_moving)) {
      return make_error(DeviceError::busy, where() + ": the table is already moving (another client?)");
    }
    if (kind != Kind::home && !bit(*before, map_.bit_homed)) {
      return make_error(DeviceError::not_homed, where() + ": home the table first");
    }
    const std::uint16_t sequence0 = before->sequence;
    const Vec3 start = before->actual;

    if (kind != Kind::home) {
      if (auto r = write_targets(target, feed_value, kind == Kind::probe ? map_.mode_probe : map_.mode_move); !r) {
        return r.error();
      }
    }
    const std::uint16_t command = kind == Kind::home ? map_.command_home : map_.command_go;
    if (auto r = send_motion_command(command, kind == Kind::home ? "home" : "go", sequence0); !r) {
      best_effort_stop();
      return r.error();
    }

    const auto limit = kind == Kind::home
                           ? std::chrono::duration_cast<Clock::duration>(options_.home_timeout)
                           : std::chrono::duration_cast<Clock::duration>(
                                 std::chrono::duration<double>(distance(start, target) / (feed / 60.0) *
                                                               options_.motion_timeout_factor) +
                                 options_.motion_timeout_slack);
    const auto deadline = Clock::now() + limit;
    for (;;) {
      if (interrupted()) {
        best_effort_stop();
        std::lock_guard lock(mutex_);
        interrupt_ = false;
        return make_error(DeviceError::stopped, where() + ": motion stopped");
      }
      auto in = read_inputs();
      if (!in) {
        best_effort_stop();
        return in.error();
      }
      if (in->sequence != sequence0) return MotionEnd{*in};
      if (bit(*in, map_.bit_alarm)) return alarm_error(*in);
      if (Clock::now() > deadline) {
        best_effort_stop();
        return make_error(DeviceError::timeout,
                          where() + ": the motion did not end within " +
                              std::to_string(std::chrono::duration<double>(limit).count()) + " s; stopped it");
      }
      sleep_interruptible(options_.poll_interval);
    }
  }

  Result<void> write_targets(const Vec3& target, std::uint16_t feed_value, std::uint16_t mode) {
    std::uint16_t xyz[6];
    for (int axis = 0; axis < 3; ++axis) {
      const double mm = axis == 0 ? target.x : axis == 1 ? target.y : target.z;
      if (auto r = encode_coordinate(map_, mm, &xyz[2 * axis]); !r) return r;
    }
    // Write everything but the command in one request when the map keeps the
    // fields together (the default); field by field otherwise.
    std::vector<std::pair<int, std::uint16_t>> fields{{map_.target_x, xyz[0]}, {map_.target_x + 1, xyz[1]},
                                                      {map_.target_y, xyz[2]}, {map_.target_y + 1, xyz[3]},
                                                      {map_.target_z, xyz[4]}, {map_.target_z + 1, xyz[5]},
                                                      {map_.feed, feed_value},  {map_.mode, mode}};
    int lo = 65536, hi = -1;
    for (const auto& [a, v] : fields) {
      lo = std::min(lo, a);
      hi = std::max(hi, a);
    }
    if (hi - lo + 1 == static_cast<int>(fields.size()) && !(map_.command >= lo && map_.command <= hi)) {
      std::vector<std::uint16_t> regs(fields.size());
      for (const auto& [a, v] : fields) regs[static_cast<std::size_t>(a - lo)] = v;
      return exchange("write target", [&](modbus_t* ctx) {
        return modbus_write_registers(ctx, lo, static_cast<int>(regs.size()), regs.data());
      });
    }
    for (const auto& [a, v] : fields) {
      const int address = a;
      const std::uint16_t value = v;
      if (auto r = exchange("write target", [&](modbus_t* ctx) { return modbus_write_register(ctx, address, value); }); !r) {
        return r;
      }
    }
    return {};
  }

  /// After a failure mid-motion: one quick attempt to stop the table.
  void best_effort_stop() {
    if (ctx_ == nullptr) return;
    (void)write_command(map_.command_stop, "stop", false, 0);
  }

  // ----- state shared with the calling threads --------------------------------

  boost::asio::any_io_executor executor_;
  const ModbusDeviceOptions options_;
  const ModbusRegisterMap map_;
  std::shared_ptr<spdlog::logger> log_;

  std::mutex mutex_;
  std::condition_variable wake_;
  std::deque<std::function<void()>> jobs_;
  bool exiting_ = false;
  bool interrupt_ = false;  ///< stop() or close() asked the running motion to end
  bool closing_ = false;
  Inputs last_inputs_;
  bool have_inputs_ = false;
  DeviceState motion_state_ = DeviceState::idle;

  std::atomic<bool> motion_pending_{false};
  std::thread worker_;

  // Worker thread only.
  modbus_t* ctx_ = nullptr;
  bool connected_ = false;
  bool opened_ = false;
};

ModbusDevice::ModbusDevice(boost::asio::any_io_executor executor, ModbusDeviceOptions options,
                           std::shared_ptr<spdlog::logger> log)
    : impl_(std::make_shared<Impl>(std::move(executor), std::move(options), std::move(log))) {
  impl_->start_worker();
}

ModbusDevice::~ModbusDevice() {
  close();
  impl_->stop_worker();
}

DeviceInfo ModbusDevice::info() const { return {impl_->where(), MachineKind::table}; }

void ModbusDevice::open(Handler<void> done) {
  auto impl = impl_;
  impl->enqueue([impl, done = std::move(done)]() mutable { impl->complete<void>(std::move(done), impl->do_open()); });
}

void ModbusDevice::close() {
  auto impl = impl_;
  {
    std::lock_guard lock(impl->mutex_);
    impl->interrupt_ = true;
    impl->closing_ = true;
  }
  impl->wake_.notify_all();
  impl->enqueue([impl] { impl->do_close(); }, true);
}

void ModbusDevice::home(Handler<Vec3> done) {
  auto impl = impl_;
  if (impl->motion_pending_.exchange(true)) {
    impl->complete<Vec3>(std::move(done), make_error(DeviceError::busy, impl->where() + ": a motion is already running"));
    return;
  }
  {
    std::lock_guard lock(impl->mutex_);
    impl->motion_state_ = DeviceState::homing;
  }
  impl->enqueue([impl, done = std::move(done)]() mutable {
    auto end = impl->do_motion(Impl::Kind::home, {}, 0);
    Result<Vec3> result = end ? Result<Vec3>(end->inputs.actual) : Result<Vec3>(end.error());
    if (end && !impl->bit(end->inputs, impl->map_.bit_homed)) {
      result = make_error(DeviceError::stopped, impl->where() + ": homing ended without the homed flag (stopped?)");
    }
    impl->motion_pending_ = false;
    impl->complete<Vec3>(std::move(done), std::move(result));
  });
}

void ModbusDevice::move_to(Vec3 target, double feed_mm_per_min, Handler<Vec3> done) {
  auto impl = impl_;
  if (auto inside = impl->options_.envelope.check(target); !inside) {
    impl->complete<Vec3>(std::move(done), inside.error());
    return;
  }
  if (impl->motion_pending_.exchange(true)) {
    impl->complete<Vec3>(std::move(done), make_error(DeviceError::busy, impl->where() + ": a motion is already running"));
    return;
  }
  {
    std::lock_guard lock(impl->mutex_);
    impl->motion_state_ = DeviceState::moving;
  }
  impl->enqueue([impl, target, feed_mm_per_min, done = std::move(done)]() mutable {
    auto end = impl->do_motion(Impl::Kind::move, target, feed_mm_per_min);
    Result<Vec3> result = end ? Result<Vec3>(end->inputs.actual) : Result<Vec3>(end.error());
    if (end && !impl->bit(end->inputs, impl->map_.bit_in_position)) {
      result = make_error(DeviceError::stopped, impl->where() + ": the move ended short of its target (stopped?)");
    }
    impl->motion_pending_ = false;
    impl->complete<Vec3>(std::move(done), std::move(result));
  });
}

void ModbusDevice::probe(Vec3 target, double feed_mm_per_min, Handler<ProbeOutcome> done) {
  auto impl = impl_;
  if (auto inside = impl->options_.envelope.check(target); !inside) {
    impl->complete<ProbeOutcome>(std::move(done), inside.error());
    return;
  }
  if (impl->motion_pending_.exchange(true)) {
    impl->complete<ProbeOutcome>(std::move(done),
                                 make_error(DeviceError::busy, impl->where() + ": a motion is already running"));
    return;
  }
  {
    std::lock_guard lock(impl->mutex_);
    impl->motion_state_ = DeviceState::probing;
  }
  impl->enqueue([impl, target, feed_mm_per_min, done = std::move(done)]() mutable {
    auto end = impl->do_motion(Impl::Kind::probe, target, feed_mm_per_min);
    Result<ProbeOutcome> result = make_error(DeviceError::io, "unset");
    if (!end) {
      result = end.error();
    } else if (impl->bit(end->inputs, impl->map_.bit_touched)) {
      result = ProbeOutcome{true, end->inputs.touch};
    } else if (impl->bit(end->inputs, impl->map_.bit_missed)) {
      result = ProbeOutcome{false, end->inputs.actual};
    } else {
      result = make_error(DeviceError::stopped, impl->where() + ": the probe move ended without touch or miss (stopped?)");
    }
    impl->motion_pending_ = false;
    impl->complete<ProbeOutcome>(std::move(done), std::move(result));
  });
}

void ModbusDevice::query_status(Handler<DeviceStatus> done) {
  auto impl = impl_;
  if (impl->motion_pending_) {
    // The worker is polling the motion: answer from its last read.
    std::unique_lock lock(impl->mutex_);
    if (impl->have_inputs_) {
      auto status = impl->to_status(impl->last_inputs_, impl->motion_state_);
      lock.unlock();
      impl->complete<DeviceStatus>(std::move(done), std::move(status));
      return;
    }
  }
  impl->enqueue([impl, done = std::move(done)]() mutable {
    if (!impl->opened_) {
      DeviceStatus s;
      s.detail = "not open";
      impl->complete<DeviceStatus>(std::move(done), std::move(s));
      return;
    }
    auto in = impl->read_inputs(false);
    if (!in) {
      impl->complete<DeviceStatus>(std::move(done), in.error());
      return;
    }
    impl->complete<DeviceStatus>(std::move(done), impl->to_status(*in, DeviceState::moving));
  });
}

void ModbusDevice::stop() {
  auto impl = impl_;
  const bool motion = impl->motion_pending_;
  if (motion) {
    {
      std::lock_guard lock(impl->mutex_);
      impl->interrupt_ = true;
    }
    impl->wake_.notify_all();
  }
  // Also when nothing of ours runs: the table may be moving for someone else.
  impl->enqueue(
      [impl] {
        if (impl->opened_) impl->best_effort_stop();
      },
      true);
}

void ModbusDevice::clear_alarm(Handler<void> done) {
  auto impl = impl_;
  impl->enqueue([impl, done = std::move(done)]() mutable {
    if (!impl->opened_) {
      impl->complete<void>(std::move(done), make_error(DeviceError::not_open, impl->where() + ": open the device first"));
      return;
    }
    if (auto r = impl->write_command(impl->map_.command_clear_alarm, "clear alarm", false); !r) {
      impl->complete<void>(std::move(done), r.error());
      return;
    }
    auto in = impl->read_inputs(false);
    if (!in) {
      impl->complete<void>(std::move(done), in.error());
      return;
    }
    if (impl->bit(*in, impl->map_.bit_alarm)) {
      impl->complete<void>(std::move(done), impl->alarm_error(*in));
      return;
    }
    impl->complete<void>(std::move(done), Result<void>());
  });
}

void ModbusDevice::start_stream(std::function<void(const ArmSample&)>, Handler<void> ended) {
  impl_->complete<void>(std::move(ended),
                        make_error(DeviceError::unsupported, impl_->where() + ": a table has no sample stream"));
}

void ModbusDevice::stop_stream() {}

}  // namespace lamina::drivers
