#pragma once
// What the device emulators (GRBL, arm, Modbus) share: the byte link the
// serial ones serve on (a pty or one TCP client, on Asio), the counters a
// test or supervisor reads, the link-fault schedule of sim/fault_spec.hpp
// (disconnect-after, disconnect-commands, reconnect-after) and the loop that
// runs an Asio emulator until told to stop.

#include <atomic>
#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>

#include <boost/asio/io_context.hpp>
#include <spdlog/logger.h>

#include "drivers/result.hpp"
#include "sim/fault_spec.hpp"

namespace lamina::sim {

/// Live knobs and counters shared with a test or a supervisor (atomic).
struct EmulatorControl {
  std::atomic<bool> faults_enabled{true};    ///< false: the FaultSpec is ignored from now on
  std::atomic<std::uint64_t> commands{0};    ///< command lines received (arm: lines sent)
  std::atomic<std::uint64_t> rx_overflow_bytes{0};  ///< bytes lost to a full receive buffer
  std::atomic<std::uint64_t> disconnects{0};
  std::atomic<std::uint64_t> resets{0};      ///< soft resets (^X, power cycles)
  std::atomic<bool> listening{false};        ///< the link is up
  std::atomic<int> port{0};                  ///< TCP port actually bound
};

/// The byte link both serial emulators (GRBL, arm) serve on.
class EmulatorLink {
public:
  struct Events {
    std::function<void()> connected;                       ///< link up / new client (a power-on)
    std::function<void(const char*, std::size_t)> received;
  };
  EmulatorLink(boost::asio::io_context& io, std::shared_ptr<spdlog::logger> log, Events events);
  ~EmulatorLink();
  EmulatorLink(const EmulatorLink&) = delete;
  EmulatorLink& operator=(const EmulatorLink&) = delete;

  /// Bring the link up; yields the endpoint ("/tmp/link" or "127.0.0.1:40123").
  drivers::Result<std::string> open_pty(const std::string& link);
  drivers::Result<std::string> open_tcp(const std::string& host, int port);
  /// Take the link down (a cable pulled) / bring it back where it was.
  void take_down();
  drivers::Result<std::string> bring_up();
  bool up() const noexcept;
  /// Queue bytes for sending (dropped while the link is down or no client).
  void send(std::string bytes);
  /// Send after `delay_ms` real milliseconds, unless the link has gone down
  /// or changed client by then (the bytes belonged to the old connection).
  void send_after(std::string bytes, double delay_ms);
  int bound_port() const noexcept;
  /// Chunks queued and not yet written (a reader that does not read makes this grow).
  std::size_t queued() const noexcept;

private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// When the link faults of a FaultSpec take a link down and bring it back,
/// in machine time (real time times time_scale). The link goes down once;
/// it comes back reconnect-after machine seconds later, or as soon as the
/// faults are disabled.
class LinkFaultSchedule {
public:
  using Clock = std::chrono::steady_clock;
  LinkFaultSchedule(const FaultSpec& faults, double time_scale, Clock::time_point started = Clock::now());

  /// The fault that takes the link down now ("disconnect-after",
  /// "disconnect-commands"), or nullptr. `commands` counts what
  /// disconnect-commands counts.
  const char* due_down(Clock::time_point now, std::uint64_t commands, bool faults_on) const;
  /// Record the link as down since `now`.
  void went_down(Clock::time_point now);
  /// The link is down by a fault and should come back now.
  bool due_up(Clock::time_point now, bool faults_on) const;
  /// Bringing it back failed: try again a reconnect-after from `now`.
  void retry_later(Clock::time_point now) { down_since_ = now; }
  bool disconnected_once() const noexcept { return disconnected_once_; }

private:
  double machine_s(Clock::duration d) const;

  const FaultSpec& faults_;
  double time_scale_;
  Clock::time_point started_, down_since_{};
  bool disconnected_once_ = false;
};

/// Opens `link` on the pty `pty_link`, or (pty_link empty) on TCP host:port,
/// and shows it up in `control`; yields the endpoint.
drivers::Result<std::string> open_link(EmulatorLink& link, EmulatorControl& control, const std::string& pty_link,
                                       const std::string& host, int port);

/// One look at the schedule for a link: takes it down when a fault is due
/// (then calls `on_down`, if any) or brings it back when it is time, keeping
/// `control` up to date. `who` names the emulator in the log.
void apply_link_faults(EmulatorLink& link, LinkFaultSchedule& schedule, EmulatorControl& control,
                       spdlog::logger& log, const char* who, const std::function<void()>& on_down = {});

/// Runs `io` until `stop` becomes true, calling `tick` every 20 ms on the
/// io thread and `shutdown` once when stopping.
void run_until_stopped(boost::asio::io_context& io, const std::atomic<bool>& stop, const std::function<void()>& tick,
                       const std::function<void()>& shutdown);

}  // namespace lamina::sim
