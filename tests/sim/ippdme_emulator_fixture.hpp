#pragma once
// Runs sim::run_ippdme_emulator on its own thread for a test: by default the
// sphere of tests/sim/modbus_emulator_fixture.hpp (radius 25 mm, bottom
// centre at (150, 150, 0)) probed with a 1 mm stylus ball, on a free port.

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <memory>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "sim/ippdme_emulator.hpp"
#include "sim/machine.hpp"
#include "tests/sim/modbus_emulator_fixture.hpp"

namespace lamina::test {

class IppdmeEmulatorThread {
public:
  explicit IppdmeEmulatorThread(sim::IppdmeEmulatorOptions options, sim::MachineOptions machine_options = default_machine(),
                                std::shared_ptr<const sim::Part> part = sphere_part())
      : machine_(std::move(part), machine_options), options_(std::move(options)) {
    control_ = std::make_shared<sim::EmulatorControl>();
    options_.control = control_;
    options_.port = 0;
    thread_ = std::thread([this] {
      auto r = sim::run_ippdme_emulator(machine_, options_, quiet_logger("ippdme-emulator"), stop_);
      if (!r) error_ = r.error().message;
      finished_ = true;
    });
    const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(10);
    while (!control_->listening && !finished_ && std::chrono::steady_clock::now() < until)
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  ~IppdmeEmulatorThread() {
    stop_ = true;
    thread_.join();
  }
  IppdmeEmulatorThread(const IppdmeEmulatorThread&) = delete;
  IppdmeEmulatorThread& operator=(const IppdmeEmulatorThread&) = delete;

  /// The emulator's machine as lamina-sim builds it: homing enforced by the protocol.
  static sim::MachineOptions default_machine() {
    sim::MachineOptions m = EmulatorThread::default_machine();
    m.require_homing = false;
    m.home_position = {m.envelope.min.x, m.envelope.min.y, m.envelope.max.z};
    return m;
  }

  int port() const { return control_->port; }
  sim::EmulatorControl& control() { return *control_; }
  const std::optional<std::string>& error() const { return error_; }
  /// The machine's clock; read only once the emulator has stopped or is idle.
  double machine_time_s() const { return machine_.machine_time_s(); }

private:
  sim::Machine machine_;
  sim::IppdmeEmulatorOptions options_;
  std::shared_ptr<sim::EmulatorControl> control_;
  std::atomic<bool> stop_{false};
  std::atomic<bool> finished_{false};
  std::optional<std::string> error_;
  std::thread thread_;
};

/// A blocking client for the few tests that speak to the server themselves.
class RawClient {
public:
  explicit RawClient(int port) {
    fd_ = ::socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(static_cast<std::uint16_t>(port));
    ::inet_pton(AF_INET, "127.0.0.1", &a.sin_addr);
    ok_ = ::connect(fd_, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0;
  }
  ~RawClient() { ::close(fd_); }
  bool ok() const { return ok_; }
  void send(const std::string& line) {
    const std::string bytes = line + "\r\n";
    (void)!::write(fd_, bytes.data(), bytes.size());
  }
  /// Lines until one starts with `until` (or 3 s pass).
  std::vector<std::string> read_until(const std::string& until) {
    std::vector<std::string> lines;
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(3);
    while (std::chrono::steady_clock::now() < deadline) {
      for (auto at = buffer_.find('\n'); at != std::string::npos; at = buffer_.find('\n')) {
        std::string line = buffer_.substr(0, at);
        buffer_.erase(0, at + 1);
        if (!line.empty() && line.back() == '\r') line.pop_back();
        lines.push_back(line);
        if (line.starts_with(until)) return lines;
      }
      pollfd p{fd_, POLLIN, 0};
      if (::poll(&p, 1, 50) <= 0) continue;
      char b[4096];
      const auto n = ::read(fd_, b, sizeof b);
      if (n <= 0) break;
      buffer_.append(b, static_cast<std::size_t>(n));
    }
    return lines;
  }

  /// Lines until the end of the transaction `tag`: its '%', or an error of
  /// severity 2 or more on it (or 3 s pass).
  std::vector<std::string> read_until_end(const std::string& tag) {
    std::vector<std::string> lines;
    for (;;) {
      auto more = read_until(tag);
      if (more.empty()) return lines;
      lines.insert(lines.end(), more.begin(), more.end());
      const std::string& last = lines.back();
      if (!last.starts_with(tag)) return lines;  // timed out
      if (last == tag + " %") return lines;
      const auto error = last.find("! Error(");
      if (error != std::string::npos) {
        const auto severity = last.find_first_of("0123456789", error);
        if (severity != std::string::npos && last[severity] >= '2') return lines;
      }
    }
  }

private:
  int fd_ = -1;
  bool ok_ = false;
  std::string buffer_;
};

}  // namespace lamina::test
