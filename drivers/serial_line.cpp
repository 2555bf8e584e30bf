#include "drivers/serial_line.hpp"

#include <boost/asio/post.hpp>
#include <boost/asio/write.hpp>

#include "drivers/errors.hpp"
#include "drivers/logger.hpp"

namespace lamina::drivers {

namespace asio = boost::asio;

std::shared_ptr<SerialLine> SerialLine::create(asio::any_io_executor executor, SerialLineOptions options,
                                               std::shared_ptr<spdlog::logger> log) {
  return std::shared_ptr<SerialLine>(new SerialLine(std::move(executor), std::move(options), std::move(log)));
}

SerialLine::SerialLine(asio::any_io_executor executor, SerialLineOptions options, std::shared_ptr<spdlog::logger> log)
    : executor_(executor), options_(std::move(options)), log_(logger_or_quiet(std::move(log))), port_(executor), line_timer_(executor) {}

Result<void> SerialLine::open(Receiver receiver) {
  close();
  boost::system::error_code ec;
  port_.open(options_.path, ec);
  if (ec) return make_error(DeviceError::disconnected, "cannot open " + options_.path + ": " + ec.message());
  using sp = asio::serial_port_base;
  port_.set_option(sp::baud_rate(options_.baud), ec);
  if (!ec) port_.set_option(sp::character_size(8), ec);
  if (!ec) port_.set_option(sp::parity(sp::parity::none), ec);
  if (!ec) port_.set_option(sp::stop_bits(sp::stop_bits::one), ec);
  if (!ec) port_.set_option(sp::flow_control(sp::flow_control::none), ec);
  if (ec) {
    port_.close(ec);
    return make_error(DeviceError::io, "cannot configure " + options_.path + ": " + ec.message());
  }
  receiver_ = std::move(receiver);
  ++generation_;
  read_more();
  return {};
}

void SerialLine::close() {
  ++generation_;
  boost::system::error_code ignored;
  if (port_.is_open()) port_.close(ignored);
  line_timer_.cancel();
  partial_.clear();
  lines_.clear();
  auto writes = std::move(writes_);
  writes_.clear();
  writing_ = false;
  for (auto& w : writes)
    if (w.second) asio::post(executor_, [h = std::move(w.second)] { h(make_error(DeviceError::not_open, "port closed")); });
  if (line_waiter_)
    asio::post(executor_, [h = std::move(line_waiter_)] { h(make_error(DeviceError::not_open, "port closed")); });
  line_waiter_ = nullptr;
}

bool SerialLine::is_open() const noexcept { return port_.is_open(); }

void SerialLine::read_more() {
  const auto generation = generation_;
  port_.async_read_some(asio::buffer(buffer_), [self = shared_from_this(), generation](
                                                   const boost::system::error_code& ec, std::size_t n) {
    if (generation != self->generation_) return;
    if (ec) {
      self->fail(make_error(DeviceError::disconnected, self->options_.path + " went away: " + ec.message()));
      return;
    }
    if (n == 0) {
      self->fail(make_error(DeviceError::disconnected, self->options_.path + " hung up"));
      return;
    }
    if (self->receiver_.bytes) {
      self->receiver_.bytes(self->buffer_, n);
    } else {
      self->partial_.append(self->buffer_, n);
      std::size_t at;
      while ((at = self->partial_.find('\n')) != std::string::npos) {
        std::string line = self->partial_.substr(0, at);
        self->partial_.erase(0, at + 1);
        if (!line.empty() && line.back() == '\r') line.pop_back();
        self->lines_.push_back(std::move(line));
      }
      if (self->partial_.size() > 4096) self->partial_.clear();  // no line end in sight: garbage
      self->deliver_lines();
    }
    if (generation == self->generation_) self->read_more();
  });
}

void SerialLine::fail(const Error& error) {
  log_->warn("serial {}: {}", options_.path, error.message);
  auto lost = receiver_.lost;
  auto waiter = std::move(line_waiter_);
  line_waiter_ = nullptr;
  close();
  if (waiter) waiter(error);
  if (lost) lost(error);
}

void SerialLine::deliver_lines() {
  if (!line_waiter_ || lines_.empty()) return;
  auto waiter = std::move(line_waiter_);
  line_waiter_ = nullptr;
  line_timer_.cancel();
  std::string line = std::move(lines_.front());
  lines_.pop_front();
  waiter(std::move(line));
}

void SerialLine::async_read_line(std::chrono::milliseconds timeout, Handler<std::string> done) {
  if (!port_.is_open()) {
    asio::post(executor_, [done = std::move(done)] { done(make_error(DeviceError::not_open, "port not open")); });
    return;
  }
  if (line_waiter_) {
    asio::post(executor_, [done = std::move(done)] { done(make_error(DeviceError::busy, "a line read is pending")); });
    return;
  }
  line_waiter_ = std::move(done);
  if (!lines_.empty()) {
    asio::post(executor_, [self = shared_from_this()] { self->deliver_lines(); });
    return;
  }
  line_timer_.expires_after(timeout);
  const auto generation = generation_;
  line_timer_.async_wait([self = shared_from_this(), generation, timeout](const boost::system::error_code& ec) {
    if (ec || generation != self->generation_ || !self->line_waiter_) return;
    auto waiter = std::move(self->line_waiter_);
    self->line_waiter_ = nullptr;
    waiter(make_error(DeviceError::timeout, "no line within " + std::to_string(timeout.count()) + " ms"));
  });
}

void SerialLine::discard_input() {
  lines_.clear();
  partial_.clear();
}

void SerialLine::async_write(std::string bytes, Handler<void> done) {
  if (!port_.is_open()) {
    if (done) asio::post(executor_, [done = std::move(done)] { done(make_error(DeviceError::not_open, "port not open")); });
    return;
  }
  writes_.emplace_back(std::move(bytes), std::move(done));
  write_next();
}

void SerialLine::write_next() {
  if (writing_ || writes_.empty()) return;
  writing_ = true;
  const auto generation = generation_;
  asio::async_write(port_, asio::buffer(writes_.front().first),
                    [self = shared_from_this(), generation](const boost::system::error_code& ec, std::size_t) {
                      if (generation != self->generation_) return;
                      self->writing_ = false;
                      auto done = std::move(self->writes_.front().second);
                      self->writes_.pop_front();
                      if (ec) {
                        const auto error = make_error(DeviceError::disconnected, "write failed: " + ec.message());
                        if (done) done(error);
                        self->fail(error);
                        return;
                      }
                      if (done) done(Result<void>{});
                      self->write_next();
                    });
}

}  // namespace lamina::drivers
