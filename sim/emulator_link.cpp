#include "sim/emulator_link.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <array>
#include <boost/asio.hpp>
#include <deque>
#include <optional>
#include <spdlog/spdlog.h>

#include "drivers/errors.hpp"
#include "sim/pty.hpp"

namespace lamina::sim {

namespace asio = boost::asio;
using asio::ip::tcp;
using drivers::DeviceError;

struct EmulatorLink::Impl {
  Impl(asio::io_context& io_in, std::shared_ptr<spdlog::logger> log_in, Events events_in)
      : io(io_in), log(std::move(log_in)), events(std::move(events_in)), retry(io_in) {}

  asio::io_context& io;
  std::shared_ptr<spdlog::logger> log;
  Events events;
  enum class Kind { none, pty, tcp } kind = Kind::none;
  std::string link_path, host;
  int port = 0;
  std::optional<Pty> pty;
  int slave_keepalive = -1;  ///< our own slave fd: the master never sees a hang-up between clients
  std::unique_ptr<asio::posix::stream_descriptor> pty_stream;
  std::unique_ptr<tcp::acceptor> acceptor;
  std::unique_ptr<tcp::socket> client;
  std::uint64_t generation = 0;  ///< bumped whenever the stream changes; stale handlers check it
  std::deque<std::string> out;
  bool writing = false;
  bool is_up = false;
  std::array<char, 1024> buffer{};
  asio::steady_timer retry;

  bool has_stream() const { return (pty_stream && pty_stream->is_open()) || (client && client->is_open()); }

  void read() {
    const auto gen = generation;
    auto handler = [this, gen](const boost::system::error_code& ec, std::size_t n) {
      if (gen != generation) return;
      if (ec) {
        if (ec == asio::error::operation_aborted) return;
        if (kind == Kind::tcp) {
          log->info("emulator link: client gone ({})", ec.message());
          client.reset();
          ++generation;
          out.clear();
          writing = false;
          return;
        }
        retry.expires_after(std::chrono::milliseconds(20));  // pty hiccup: try again
        retry.async_wait([this, gen](const boost::system::error_code& e) {
          if (!e && gen == generation) read();
        });
        return;
      }
      if (events.received) events.received(buffer.data(), n);
      if (gen == generation) read();
    };
    if (pty_stream) pty_stream->async_read_some(asio::buffer(buffer), handler);
    else if (client) client->async_read_some(asio::buffer(buffer), handler);
  }

  void write_next() {
    if (writing || out.empty() || !has_stream()) return;
    writing = true;
    const auto gen = generation;
    auto handler = [this, gen](const boost::system::error_code& ec, std::size_t) {
      if (gen != generation) return;
      writing = false;
      if (ec) {
        out.clear();
        return;
      }
      out.pop_front();
      write_next();
    };
    if (pty_stream) asio::async_write(*pty_stream, asio::buffer(out.front()), handler);
    else asio::async_write(*client, asio::buffer(out.front()), handler);
  }

  drivers::Result<std::string> up_pty() {
    auto opened = Pty::open(link_path);
    if (!opened) return opened.error();
    pty.emplace(std::move(opened.value()));
    slave_keepalive = ::open(pty->slave_path().c_str(), O_RDWR | O_NOCTTY | O_NONBLOCK);
    const int fd = ::dup(pty->master_fd());
    if (fd < 0) return drivers::make_error(DeviceError::io, "dup of the pty master failed");
    ++generation;
    pty_stream = std::make_unique<asio::posix::stream_descriptor>(io, fd);
    is_up = true;
    read();
    if (events.connected) events.connected();
    return link_path;
  }

  void accept() {
    acceptor->async_accept([this](const boost::system::error_code& ec, tcp::socket socket) {
      if (ec) return;  // acceptor closed
      if (client) client->close();
      ++generation;
      out.clear();
      writing = false;
      client = std::make_unique<tcp::socket>(std::move(socket));
      boost::system::error_code ignored;
      client->set_option(tcp::no_delay(true), ignored);
      read();
      if (events.connected) events.connected();
      accept();
    });
  }

  drivers::Result<std::string> up_tcp() {
    boost::system::error_code ec;
    const auto address = asio::ip::make_address(host, ec);
    if (ec) return drivers::make_error(DeviceError::rejected, "bad listen address '" + host + "': " + ec.message());
    auto a = std::make_unique<tcp::acceptor>(io);
    const tcp::endpoint endpoint(address, static_cast<unsigned short>(port));
    a->open(endpoint.protocol(), ec);
    if (!ec) a->set_option(tcp::acceptor::reuse_address(true), ec);
    if (!ec) a->bind(endpoint, ec);
    if (!ec) a->listen(4, ec);
    if (ec)
      return drivers::make_error(DeviceError::io,
                                 "cannot listen on " + host + ":" + std::to_string(port) + ": " + ec.message());
    port = a->local_endpoint().port();
    acceptor = std::move(a);
    is_up = true;
    accept();
    return host + ":" + std::to_string(port);
  }
};

EmulatorLink::EmulatorLink(asio::io_context& io, std::shared_ptr<spdlog::logger> log, Events events)
    : impl_(std::make_unique<Impl>(io, std::move(log), std::move(events))) {}

EmulatorLink::~EmulatorLink() { take_down(); }

drivers::Result<std::string> EmulatorLink::open_pty(const std::string& link) {
  impl_->kind = Impl::Kind::pty;
  impl_->link_path = link;
  return impl_->up_pty();
}

drivers::Result<std::string> EmulatorLink::open_tcp(const std::string& host, int port) {
  impl_->kind = Impl::Kind::tcp;
  impl_->host = host;
  impl_->port = port;
  return impl_->up_tcp();
}

void EmulatorLink::take_down() {
  auto& i = *impl_;
  ++i.generation;
  i.out.clear();
  i.writing = false;
  i.retry.cancel();
  boost::system::error_code ignored;
  if (i.pty_stream) {
    i.pty_stream->close(ignored);
    i.pty_stream.reset();
  }
  if (i.slave_keepalive >= 0) {
    ::close(i.slave_keepalive);
    i.slave_keepalive = -1;
  }
  if (i.pty) {
    i.pty->close();
    i.pty.reset();
  }
  if (i.client) {
    i.client->close(ignored);
    i.client.reset();
  }
  if (i.acceptor) {
    i.acceptor->close(ignored);
    i.acceptor.reset();
  }
  i.is_up = false;
}

drivers::Result<std::string> EmulatorLink::bring_up() {
  switch (impl_->kind) {
    case Impl::Kind::pty: return impl_->up_pty();
    case Impl::Kind::tcp: return impl_->up_tcp();
    case Impl::Kind::none: break;
  }
  return drivers::make_error(DeviceError::not_open, "emulator link was never opened");
}

bool EmulatorLink::up() const noexcept { return impl_->is_up; }
int EmulatorLink::bound_port() const noexcept { return impl_->port; }
std::size_t EmulatorLink::queued() const noexcept { return impl_->out.size(); }

void EmulatorLink::send(std::string bytes) {
  if (!impl_->is_up || !impl_->has_stream() || bytes.empty()) return;
  impl_->out.push_back(std::move(bytes));
  impl_->write_next();
}

void EmulatorLink::send_after(std::string bytes, double delay_ms) {
  auto& i = *impl_;
  auto timer = std::make_shared<asio::steady_timer>(i.io);
  timer->expires_after(std::chrono::microseconds(static_cast<long long>(delay_ms * 1000)));
  const auto generation = i.generation;
  timer->async_wait([this, timer, bytes = std::move(bytes), generation](const boost::system::error_code& ec) mutable {
    if (!ec && generation == impl_->generation) send(std::move(bytes));
  });
}

// ---------------------------------------------------------------------------

LinkFaultSchedule::LinkFaultSchedule(const FaultSpec& faults, double time_scale, Clock::time_point started)
    : faults_(faults), time_scale_(time_scale), started_(started) {}

double LinkFaultSchedule::machine_s(Clock::duration d) const {
  return std::chrono::duration<double>(d).count() * time_scale_;
}

const char* LinkFaultSchedule::due_down(Clock::time_point now, std::uint64_t commands, bool faults_on) const {
  if (disconnected_once_ || !faults_on) return nullptr;
  if (faults_.disconnect_after_s && machine_s(now - started_) >= *faults_.disconnect_after_s) return "disconnect-after";
  if (faults_.disconnect_after_commands && commands >= *faults_.disconnect_after_commands) return "disconnect-commands";
  return nullptr;
}

void LinkFaultSchedule::went_down(Clock::time_point now) {
  disconnected_once_ = true;
  down_since_ = now;
}

bool LinkFaultSchedule::due_up(Clock::time_point now, bool faults_on) const {
  if (!disconnected_once_) return false;
  if (!faults_on) return true;
  return faults_.reconnect_after_s && machine_s(now - down_since_) >= *faults_.reconnect_after_s;
}

drivers::Result<std::string> open_link(EmulatorLink& link, EmulatorControl& control, const std::string& pty_link,
                                       const std::string& host, int port) {
  auto endpoint = pty_link.empty() ? link.open_tcp(host, port) : link.open_pty(pty_link);
  if (!endpoint) return endpoint;
  control.listening = true;
  control.port = link.bound_port();
  return endpoint;
}

void apply_link_faults(EmulatorLink& link, LinkFaultSchedule& schedule, EmulatorControl& control,
                       spdlog::logger& log, const char* who, const std::function<void()>& on_down) {
  const auto now = LinkFaultSchedule::Clock::now();
  const bool faults_on = control.faults_enabled.load();
  if (link.up()) {
    const char* why = schedule.due_down(now, control.commands.load(), faults_on);
    if (!why) return;
    log.info("{}: fault: link down ({})", who, why);
    schedule.went_down(now);
    ++control.disconnects;
    control.listening = false;
    link.take_down();
    if (on_down) on_down();
    return;
  }
  if (!schedule.due_up(now, faults_on)) return;
  if (auto up = link.bring_up()) {
    control.listening = true;
    log.info("{}: link back on {}", who, *up);
  } else {
    log.warn("{}: cannot bring the link back: {}", who, up.error().message);
    schedule.retry_later(now);
  }
}

void run_until_stopped(asio::io_context& io, const std::atomic<bool>& stop, const std::function<void()>& tick,
                       const std::function<void()>& shutdown) {
  asio::steady_timer ticker(io);
  std::function<void()> next = [&] {
    if (stop.load()) {
      shutdown();
      io.stop();
      return;
    }
    tick();
    ticker.expires_after(std::chrono::milliseconds(20));
    ticker.async_wait([&](const boost::system::error_code& ec) {
      if (!ec) next();
    });
  };
  next();
  io.run();
}

}  // namespace lamina::sim
