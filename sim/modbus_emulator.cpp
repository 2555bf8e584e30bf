#include "sim/modbus_emulator.hpp"

#include <arpa/inet.h>
#include <modbus/modbus.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstring>
#include <functional>
#include <optional>
#include <thread>
#include <utility>
#include <vector>

#include "drivers/errors.hpp"
#include "sim/emulator_link.hpp"
#include "sim/pty.hpp"

// Replies take a detour so that drop= and corrupt= can damage them:
//
//   link fd --request--> modbus_receive (libmodbus reads the link itself)
//   modbus_reply --> reply_in_ ==socketpair==> reply_out_ --> ByteFaults --> link fd
//
// libmodbus writes a whole frame (with its CRC, or its MBAP header) with one
// send()/write(), so the emulator reads back exactly the bytes it was told
// were sent.

namespace lamina::sim {

namespace {

using Clock = std::chrono::steady_clock;
using drivers::DeviceError;
using drivers::ModbusAlarm;
using drivers::ModbusRegisterMap;

drivers::Error os_error(const std::string& what) {
  return drivers::make_error(DeviceError::io, what + ": " + std::strerror(errno));
}

/// A libmodbus context that never connects: the emulator hands it descriptors.
struct ContextDeleter {
  void operator()(modbus_t* ctx) const noexcept {
    modbus_set_socket(ctx, -1);  // the emulator owns and closes the descriptors
    modbus_free(ctx);
  }
};
struct MappingDeleter {
  void operator()(modbus_mapping_t* m) const noexcept { modbus_mapping_free(m); }
};

class ModbusEmulator {
public:
  ModbusEmulator(Machine& machine, const ModbusEmulatorOptions& options, std::shared_ptr<spdlog::logger> log,
                 const std::atomic<bool>& stop)
      : machine_(machine),
        options_(options),
        map_(options.map),
        log_(std::move(log)),
        stop_(stop),
        control_(options.control ? options.control : std::make_shared<ModbusEmulatorControl>()),
        byte_faults_(options.faults, options.seed ^ 0x5bd1e995ull),
        link_faults_(options.faults, options.time_scale) {}

  ~ModbusEmulator() {
    take_link_down();
    for (int fd : {reply_in_, reply_out_})
      if (fd >= 0) ::close(fd);
  }

  drivers::Result<void> run() {
    if (auto valid = map_.validate(); !valid) return valid;
    if (!(options_.time_scale > 0)) return drivers::make_error(DeviceError::rejected, "time scale must be positive");
    if (auto r = make_context(); !r) return r;
    if (auto r = bring_link_up(); !r) return r;
    if (options_.on_ready) options_.on_ready(endpoint());

    while (!stop_.load()) {
      apply_link_faults();
      if (!link_up_) {
        std::this_thread::sleep_for(std::chrono::milliseconds(5));
        continue;
      }
      if (auto r = serve_once(); !r) return r;
    }
    return {};
  }

private:
  // ----- set-up -----------------------------------------------------------

  drivers::Result<void> make_context() {
    modbus_t* raw = nullptr;
    if (options_.transport == ModbusTransport::tcp) {
      raw = modbus_new_tcp(options_.host.c_str(), options_.port);
    } else {
      // The device name is never opened: the pty master is handed over below.
      raw = modbus_new_rtu(options_.pty_link.c_str(), options_.baud, options_.parity, 8, 1);
    }
    if (raw == nullptr) return os_error("libmodbus context");
    ctx_.reset(raw);
    if (options_.transport == ModbusTransport::rtu) modbus_set_slave(raw, options_.unit);
    modbus_set_error_recovery(raw, MODBUS_ERROR_RECOVERY_NONE);
    modbus_set_byte_timeout(raw, 0, 200000);
    header_length_ = modbus_get_header_length(raw);

    int pair[2];
    if (::socketpair(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0, pair) != 0) return os_error("socketpair for replies");
    reply_in_ = pair[0];
    reply_out_ = pair[1];

    const int hold_begin = map_.holding_begin();
    const int in_begin = map_.input_begin();
    mapping_.reset(modbus_mapping_new_start_address(0, 0, 0, 0, static_cast<unsigned>(hold_begin),
                                                    static_cast<unsigned>(map_.holding_end() - hold_begin),
                                                    static_cast<unsigned>(in_begin),
                                                    static_cast<unsigned>(map_.input_end() - in_begin)));
    if (!mapping_) return os_error("modbus_mapping_new_start_address");
    return {};
  }

  std::string endpoint() const {
    if (options_.transport == ModbusTransport::tcp) return options_.host + ":" + std::to_string(bound_port_);
    return options_.pty_link;
  }

  drivers::Result<void> bring_link_up() {
    if (options_.transport == ModbusTransport::tcp) {
      const int fd = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
      if (fd < 0) return os_error("socket");
      const int yes = 1;
      ::setsockopt(fd, SOL_SOCKET, SO_REUSEADDR, &yes, sizeof yes);
      sockaddr_in addr{};
      addr.sin_family = AF_INET;
      addr.sin_port = htons(static_cast<std::uint16_t>(bound_port_ != 0 ? bound_port_ : options_.port));
      if (::inet_pton(AF_INET, options_.host.c_str(), &addr.sin_addr) != 1) {
        ::close(fd);
        return drivers::make_error(DeviceError::rejected, "listen address '" + options_.host + "' is not an IPv4 address");
      }
      if (::bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr) != 0 || ::listen(fd, 8) != 0) {
        auto error = os_error("listen on " + options_.host + ":" + std::to_string(ntohs(addr.sin_port)));
        ::close(fd);
        return error;
      }
      socklen_t len = sizeof addr;
      ::getsockname(fd, reinterpret_cast<sockaddr*>(&addr), &len);
      bound_port_ = ntohs(addr.sin_port);
      listen_fd_ = fd;
      control_->port = bound_port_;
    } else {
      auto pty = Pty::open(options_.pty_link);
      if (!pty) return pty.error();
      pty_.emplace(std::move(pty).value());
      modbus_set_socket(ctx_.get(), pty_->master_fd());
    }
    link_up_ = true;
    control_->listening = true;
    return {};
  }

  void take_link_down() noexcept {
    for (int fd : clients_) ::close(fd);
    clients_.clear();
    if (listen_fd_ >= 0) ::close(listen_fd_);
    listen_fd_ = -1;
    if (ctx_) modbus_set_socket(ctx_.get(), -1);
    pty_.reset();
    link_up_ = false;
    control_->listening = false;
  }

  bool faults_on() const noexcept { return control_->faults_enabled.load(); }

  void apply_link_faults() {
    const auto now = Clock::now();
    if (link_up_) {
      const char* why = link_faults_.due_down(now, control_->commands.load(), faults_on());
      if (!why) return;
      log_->info("modbus emulator: fault: link down ({})", why);
      link_faults_.went_down(now);
      ++control_->disconnects;
      take_link_down();
      return;
    }
    if (!link_faults_.due_up(now, faults_on())) return;
    if (auto r = bring_link_up(); r) {
      log_->info("modbus emulator: link back up on {}", endpoint());
    } else {
      log_->warn("modbus emulator: cannot bring the link back: {}", r.error().message);
      link_faults_.retry_later(now);
    }
  }

  // ----- the poll loop ------------------------------------------------------

  drivers::Result<void> serve_once() {
    std::vector<pollfd> fds;
    if (options_.transport == ModbusTransport::tcp) {
      fds.push_back({listen_fd_, POLLIN, 0});
      for (int fd : clients_) fds.push_back({fd, POLLIN, 0});
    } else {
      fds.push_back({pty_->master_fd(), POLLIN, 0});
    }
    // Wake up at least when the running motion ends, so state advances even
    // with no client polling (the sequence number is "when a move ends").
    int timeout_ms = 20;
    const int rc = ::poll(fds.data(), fds.size(), timeout_ms);
    advance(Clock::now());
    if (rc < 0) {
      if (errno == EINTR) return {};
      return os_error("poll");
    }
    if (rc == 0) return {};

    if (options_.transport == ModbusTransport::rtu) {
      const short ev = fds[0].revents;
      if (ev & POLLIN) {
        handle_request(pty_->master_fd());
      } else if (ev & (POLLHUP | POLLERR)) {
        // No one has the slave open: a pty master reports hang-up until a
        // client opens the link. Do not spin.
        std::this_thread::sleep_for(std::chrono::milliseconds(2));
      }
      return {};
    }

    if (fds[0].revents & POLLIN) {
      const int client = ::accept4(listen_fd_, nullptr, nullptr, SOCK_CLOEXEC);
      if (client >= 0) {
        const int yes = 1;
        ::setsockopt(client, IPPROTO_TCP, TCP_NODELAY, &yes, sizeof yes);
        clients_.push_back(client);
        log_->debug("modbus emulator: client connected (fd {})", client);
      }
    }
    std::vector<int> gone;
    for (std::size_t i = 1; i < fds.size() && link_up_; ++i) {
      if (fds[i].revents & (POLLIN | POLLHUP | POLLERR)) {
        if (!handle_request(fds[i].fd)) gone.push_back(fds[i].fd);
      }
    }
    for (int fd : gone) {
      ::close(fd);
      clients_.erase(std::remove(clients_.begin(), clients_.end(), fd), clients_.end());
      log_->debug("modbus emulator: client gone (fd {})", fd);
    }
    return {};
  }

  /// One request from `fd`; false when the connection is finished (TCP).
  bool handle_request(int fd) {
    modbus_set_socket(ctx_.get(), fd);
    std::uint8_t req[MODBUS_TCP_MAX_ADU_LENGTH];
    const int len = modbus_receive(ctx_.get(), req);
    if (len < 0) {
      if (options_.transport == ModbusTransport::rtu) {
        if (errno != EIO) log_->debug("modbus emulator: bad frame: {}", modbus_strerror(errno));
        tcflush_quiet();
        return true;
      }
      return false;  // closed, reset, or garbage: drop the connection
    }
    if (len == 0) return true;  // RTU frame for another unit
    const auto requests = ++control_->requests;
    const auto& f = options_.faults;

    if (faults_on() && f.silence_after_requests && requests > *f.silence_after_requests) {
      log_->debug("modbus emulator: fault: silent on request {}", requests);
      return true;
    }
    if (faults_on() && f.delay_ms > 0) sleep_checking_stop(f.delay_ms);
    if (faults_on() && f.modbus_exception_every && requests % *f.modbus_exception_every == 0) {
      log_->debug("modbus emulator: fault: exception 4 on request {}", requests);
      ++control_->exceptions;
      return send_reply(fd, [&] { return modbus_reply_exception(ctx_.get(), req, MODBUS_EXCEPTION_SLAVE_OR_SERVER_FAILURE); }) ||
             options_.transport == ModbusTransport::rtu;
    }

    const auto now = Clock::now();
    advance(now);
    if (const auto command = command_in_request(req, len); command && *command != 0) {
      const bool motion_command = *command != map_.command_stop && *command != map_.command_clear_alarm;
      if (motion_command && motion_) {
        ++control_->exceptions;
        return send_reply(fd, [&] { return modbus_reply_exception(ctx_.get(), req, MODBUS_EXCEPTION_SLAVE_OR_SERVER_BUSY); }) ||
               options_.transport == ModbusTransport::rtu;
      }
    }
    refresh_inputs(now);
    if (!send_reply(fd, [&] { return modbus_reply(ctx_.get(), req, len, mapping_.get()); })) {
      return options_.transport == ModbusTransport::rtu;
    }
    take_command(now);
    refresh_inputs(now);
    return true;
  }

  void tcflush_quiet() noexcept { modbus_flush(ctx_.get()); }

  /// Has libmodbus build a reply (`build`: modbus_reply or
  /// modbus_reply_exception) into the socket pair, damages it as drop= and
  /// corrupt= say, and writes it to `fd`. False when the reply could not be
  /// built or written.
  bool send_reply(int fd, const std::function<int()>& build) {
    modbus_set_socket(ctx_.get(), reply_in_);
    const int sent = build();
    modbus_set_socket(ctx_.get(), fd);
    if (sent < 0) {
      log_->debug("modbus emulator: reply failed: {}", modbus_strerror(errno));
      char rest[MODBUS_TCP_MAX_ADU_LENGTH];  // a part written before the failure is not sent later
      while (::recv(reply_out_, rest, sizeof rest, MSG_DONTWAIT) > 0) {
      }
      return false;
    }
    std::string frame(static_cast<std::size_t>(sent), '\0');
    for (std::size_t got = 0; got < frame.size();) {  // already in the pair's buffer: never blocks
      const auto n = ::recv(reply_out_, frame.data() + got, frame.size() - got, 0);
      if (n < 0 && errno == EINTR) continue;
      if (n <= 0) return false;
      got += static_cast<std::size_t>(n);
    }
    if (faults_on() && byte_faults_.active()) {
      // TCP: only the MBAP header and the function code may be corrupted.
      const std::size_t corruptible = options_.transport == ModbusTransport::tcp
                                          ? static_cast<std::size_t>(header_length_) + 1
                                          : std::string::npos;
      const auto dropped = byte_faults_.dropped(), corrupted = byte_faults_.corrupted();
      if (byte_faults_.apply(frame, corruptible) > 0) {
        ++control_->damaged_replies;
        control_->dropped_bytes += byte_faults_.dropped() - dropped;
        control_->corrupted_bytes += byte_faults_.corrupted() - corrupted;
        log_->debug("modbus emulator: fault: reply {} damaged ({} dropped, {} corrupted)", control_->requests.load(),
                    byte_faults_.dropped() - dropped, byte_faults_.corrupted() - corrupted);
      }
    }
    return write_all(fd, frame);
  }

  /// Writes all of `bytes` to the link; false when it failed (a closed TCP
  /// client, or a pty no one reads for 200 ms).
  bool write_all(int fd, const std::string& bytes) {
    std::size_t done = 0;
    int stalls = 0;
    while (done < bytes.size()) {
      const auto n = options_.transport == ModbusTransport::tcp
                         ? ::send(fd, bytes.data() + done, bytes.size() - done, MSG_NOSIGNAL)
                         : ::write(fd, bytes.data() + done, bytes.size() - done);
      if (n > 0) {
        done += static_cast<std::size_t>(n);
        continue;
      }
      if (n < 0 && errno == EINTR) continue;
      if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK) && ++stalls <= 4) {
        pollfd p{fd, POLLOUT, 0};
        ::poll(&p, 1, 50);
        continue;
      }
      log_->debug("modbus emulator: reply not written: {}", n < 0 ? std::strerror(errno) : "no progress");
      return false;
    }
    return true;
  }

  void sleep_checking_stop(double ms) {
    const auto until = Clock::now() + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double, std::milli>(ms));
    while (!stop_.load() && Clock::now() < until) {
      const Clock::duration left = until - Clock::now();
      std::this_thread::sleep_for(std::min<Clock::duration>(std::chrono::milliseconds(10), left));
    }
  }

  /// The value a write request puts in the command register, if it does.
  std::optional<std::uint16_t> command_in_request(const std::uint8_t* req, int len) const {
    const int h = header_length_;
    if (len < h + 5) return std::nullopt;
    const int function = req[h];
    const int address = (req[h + 1] << 8) | req[h + 2];
    if (function == MODBUS_FC_WRITE_SINGLE_REGISTER) {
      if (address != map_.command) return std::nullopt;
      return static_cast<std::uint16_t>((req[h + 3] << 8) | req[h + 4]);
    }
    if (function == MODBUS_FC_WRITE_MULTIPLE_REGISTERS) {
      const int count = (req[h + 3] << 8) | req[h + 4];
      const int offset = map_.command - address;
      if (offset < 0 || offset >= count || len < h + 6 + 2 * (offset + 1)) return std::nullopt;
      const int at = h + 6 + 2 * offset;
      return static_cast<std::uint16_t>((req[at] << 8) | req[at + 1]);
    }
    return std::nullopt;
  }

  // ----- the machine --------------------------------------------------------

  std::uint16_t& holding(int address) { return mapping_->tab_registers[address - map_.holding_begin()]; }
  std::uint16_t* input(int address) { return &mapping_->tab_input_registers[address - map_.input_begin()]; }

  double motion_elapsed_s(Clock::time_point now) const {
    return std::chrono::duration<double>(now - motion_start_).count() * options_.time_scale;
  }

  /// Finish the running motion once its machine time has passed.
  void advance(Clock::time_point now) {
    if (!motion_ || motion_elapsed_s(now) < motion_->duration_s) return;
    in_position_ = true;
    if (motion_kind_ == MotionKind::probe) {
      touched_ = motion_->touched;
      missed_ = !motion_->touched;
      if (touched_) touch_ = motion_->touch_position;
    }
    motion_.reset();
    ++sequence_;
    log_->debug("modbus emulator: move {} ended", sequence_);
  }

  void raise_alarm(ModbusAlarm alarm, const std::string& why) {
    alarm_ = alarm;
    log_->info("modbus emulator: alarm {}: {}", static_cast<int>(alarm), why);
  }

  void take_command(Clock::time_point now) {
    const std::uint16_t command = holding(map_.command);
    if (command == 0) return;
    holding(map_.command) = 0;  // taken
    ++control_->commands;
    if (command == map_.command_stop) {
      if (motion_) {
        machine_.interrupt(*motion_, std::min(motion_elapsed_s(now), motion_->duration_s));
        motion_.reset();
        in_position_ = false;
        ++sequence_;
      }
      return;
    }
    if (command == map_.command_clear_alarm) {
      alarm_ = ModbusAlarm::none;
      return;
    }
    if (alarm_ != ModbusAlarm::none) return;  // motion refused until the alarm is cleared
    if (command == map_.command_home) {
      start(machine_.home(), MotionKind::home, now);
      return;
    }
    if (command != map_.command_go) {
      raise_alarm(ModbusAlarm::bad_request, "unknown command " + std::to_string(command));
      return;
    }
    if (!machine_.homed()) {
      raise_alarm(ModbusAlarm::not_homed, "go before home");
      return;
    }
    const std::uint16_t mode = holding(map_.mode);
    const double feed = drivers::decode_feed(map_, holding(map_.feed));
    if ((mode != map_.mode_move && mode != map_.mode_probe) || !(feed > 0)) {
      raise_alarm(ModbusAlarm::bad_request, "mode " + std::to_string(mode) + ", feed " + std::to_string(feed));
      return;
    }
    const Vec3 target{drivers::decode_coordinate(map_, &holding(map_.target_x)),
                      drivers::decode_coordinate(map_, &holding(map_.target_y)),
                      drivers::decode_coordinate(map_, &holding(map_.target_z))};
    if (mode == map_.mode_probe) {
      start(machine_.probe(target, feed), MotionKind::probe, now);
    } else {
      start(machine_.move(target, feed), MotionKind::move, now);
    }
  }

  enum class MotionKind { move, probe, home };

  void start(drivers::Result<Motion> motion, MotionKind kind, Clock::time_point now) {
    if (!motion) {
      const auto& e = motion.error();
      if (e.code == drivers::make_error_code(DeviceError::outside_envelope)) {
        raise_alarm(ModbusAlarm::outside_envelope, e.message);
      } else if (e.code == drivers::make_error_code(DeviceError::probe_in_contact)) {
        raise_alarm(ModbusAlarm::probe_in_contact, e.message);
      } else if (e.code == drivers::make_error_code(DeviceError::not_homed)) {
        raise_alarm(ModbusAlarm::not_homed, e.message);
      } else {
        raise_alarm(ModbusAlarm::bad_request, e.message);
      }
      return;
    }
    motion_ = std::move(motion).value();
    motion_kind_ = kind;
    motion_start_ = now;
    in_position_ = false;
    touched_ = false;
    missed_ = false;
    advance(now);  // a zero-length motion ends at once
  }

  void refresh_inputs(Clock::time_point now) {
    const bool moving = motion_.has_value();
    const bool homing = moving && motion_kind_ == MotionKind::home;
    const Vec3 position = moving ? motion_->at(std::min(motion_elapsed_s(now), motion_->duration_s)) : machine_.position();
    std::uint16_t status = 0;
    auto set = [&status](int bit, bool on) {
      if (on) status = static_cast<std::uint16_t>(status | (1u << bit));
    };
    set(map_.bit_ready, !moving && alarm_ == ModbusAlarm::none);
    set(map_.bit_moving, moving);
    set(map_.bit_in_position, in_position_);
    set(map_.bit_touched, touched_);
    set(map_.bit_alarm, alarm_ != ModbusAlarm::none);
    set(map_.bit_homed, machine_.homed() && !homing);
    set(map_.bit_missed, missed_);
    *input(map_.status) = status;
    *input(map_.alarm_code) = static_cast<std::uint16_t>(alarm_);
    *input(map_.sequence) = sequence_;
    put(map_.actual_x, position.x);
    put(map_.actual_y, position.y);
    put(map_.actual_z, position.z);
    put(map_.touch_x, touch_.x);
    put(map_.touch_y, touch_.y);
    put(map_.touch_z, touch_.z);
  }

  void put(int address, double mm) {
    // Positions inside any sane envelope fit; a value that does not is
    // clamped to zero rather than wrapped.
    if (!drivers::encode_coordinate(map_, mm, input(address))) (void)drivers::encode_coordinate(map_, 0.0, input(address));
  }

  Machine& machine_;
  const ModbusEmulatorOptions& options_;
  const ModbusRegisterMap map_;
  std::shared_ptr<spdlog::logger> log_;
  const std::atomic<bool>& stop_;
  std::shared_ptr<ModbusEmulatorControl> control_;
  ByteFaults byte_faults_;
  LinkFaultSchedule link_faults_;

  std::unique_ptr<modbus_t, ContextDeleter> ctx_;
  std::unique_ptr<modbus_mapping_t, MappingDeleter> mapping_;
  int header_length_ = 0;
  int reply_in_ = -1;   ///< libmodbus writes replies here ...
  int reply_out_ = -1;  ///< ... and the emulator reads them back here

  // Link.
  bool link_up_ = false;
  int listen_fd_ = -1;
  int bound_port_ = 0;
  std::vector<int> clients_;
  std::optional<Pty> pty_;

  // Machine state as the registers show it.
  std::optional<Motion> motion_;
  MotionKind motion_kind_ = MotionKind::move;
  Clock::time_point motion_start_{};
  std::uint16_t sequence_ = 0;
  ModbusAlarm alarm_ = ModbusAlarm::none;
  bool in_position_ = false;
  bool touched_ = false;
  bool missed_ = false;
  Vec3 touch_{};
};

}  // namespace

drivers::Result<void> run_modbus_emulator(Machine& machine, const ModbusEmulatorOptions& options,
                                          std::shared_ptr<spdlog::logger> log, const std::atomic<bool>& stop) {
  if (!log) return drivers::make_error(DeviceError::rejected, "run_modbus_emulator needs a logger");
  ModbusEmulator emulator(machine, options, std::move(log), stop);
  return emulator.run();
}

}  // namespace lamina::sim
