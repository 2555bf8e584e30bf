#pragma once
// A serial port on Boost.Asio's serial_port, opened by path (a /dev/ttyUSB0,
// or the symlink lamina-sim --pty makes), delivering bytes as they come and
// lines on request, each read bounded by a timeout. When the port vanishes
// (cable pulled, pty gone) the reader reports it once; reopen() tries again,
// and the owner retries until the path is back.
//
// Not thread-safe: use it from its executor (a strand) only.

#include <chrono>
#include <deque>
#include <functional>
#include <memory>
#include <string>

#include <boost/asio/any_io_executor.hpp>
#include <boost/asio/serial_port.hpp>
#include <boost/asio/steady_timer.hpp>
#include <spdlog/logger.h>

#include "drivers/device.hpp"
#include "drivers/result.hpp"

namespace lamina::drivers {

struct SerialLineOptions {
  std::string path;          ///< device or symlink
  unsigned baud = 115200;    ///< 8N1, no flow control
};

class SerialLine : public std::enable_shared_from_this<SerialLine> {
public:
  /// Bytes as they arrive; `lost` once when the port goes away (then closed).
  struct Receiver {
    std::function<void(const char*, std::size_t)> bytes;
    std::function<void(const Error&)> lost;
  };

  static std::shared_ptr<SerialLine> create(boost::asio::any_io_executor executor, SerialLineOptions options,
                                            std::shared_ptr<spdlog::logger> log);

  /// Open the port and start reading. With a receiver, bytes go to it;
  /// without, they are split into lines for async_read_line().
  Result<void> open(Receiver receiver = {});
  void close();
  bool is_open() const noexcept;
  const SerialLineOptions& options() const noexcept { return options_; }

  /// Write all bytes (in order with earlier writes).
  void async_write(std::string bytes, Handler<void> done = {});
  /// The next complete line (CR LF stripped), timeout, or disconnected.
  void async_read_line(std::chrono::milliseconds timeout, Handler<std::string> done);
  /// Forget buffered input (lines not yet read).
  void discard_input();

private:
  SerialLine(boost::asio::any_io_executor executor, SerialLineOptions options, std::shared_ptr<spdlog::logger> log);
  void read_more();
  void fail(const Error& error);
  void write_next();
  void deliver_lines();

  boost::asio::any_io_executor executor_;
  SerialLineOptions options_;
  std::shared_ptr<spdlog::logger> log_;
  boost::asio::serial_port port_;
  Receiver receiver_;
  std::uint64_t generation_ = 0;   ///< bumped on close: stale completions are ignored
  char buffer_[512];
  std::deque<std::pair<std::string, Handler<void>>> writes_;
  bool writing_ = false;
  std::string partial_;
  std::deque<std::string> lines_;
  Handler<std::string> line_waiter_;
  boost::asio::steady_timer line_timer_;
};

}  // namespace lamina::drivers
