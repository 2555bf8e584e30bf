#include "protocol/server.hpp"

#include <system_error>

#include <boost/asio/io_context.hpp>
#include <boost/asio/steady_timer.hpp>
#include <spdlog/sinks/null_sink.h>

#include "protocol/server_internal.hpp"

namespace lamina::protocol {

using namespace detail;
using tcp = net::ip::tcp;

struct Server::Impl : std::enable_shared_from_this<Server::Impl> {
  Impl(net::io_context& io, std::shared_ptr<ServerContext> shared) : io_(io), acceptor_(io), retry_(io), context_(std::move(shared)) {}

  void do_accept() {
    acceptor_.async_accept(net::make_strand(io_), [self = shared_from_this()](beast::error_code ec, tcp::socket socket) {
      self->on_accept(ec, std::move(socket));
    });
  }

  void on_accept(beast::error_code ec, tcp::socket socket) {
    if (ec == net::error::operation_aborted || !acceptor_.is_open()) return;
    if (ec) {
      // Out of file descriptors and the like: wait a little instead of spinning.
      context_->logger->warn("accept failed: {}", ec.message());
      retry_.expires_after(std::chrono::milliseconds(100));
      retry_.async_wait([self = shared_from_this()](beast::error_code wait_ec) {
        if (!wait_ec) self->do_accept();
      });
      return;
    }
    // Every connection is admitted: it may be the operator's, from the same
    // address as a crowd. The budgets make room (SessionManager).
    start_http_session(std::move(socket), context_);
    do_accept();
  }

  net::io_context& io_;
  tcp::acceptor acceptor_;
  net::steady_timer retry_;
  std::shared_ptr<ServerContext> context_;
};

Server::Server(net::io_context& io, ServerOptions options, std::shared_ptr<ScanService> service,
               std::shared_ptr<const TokenStore> tokens, std::shared_ptr<EventHub> hub,
               std::shared_ptr<spdlog::logger> logger) {
  auto context = std::make_shared<ServerContext>();
  context->options = std::move(options);
  context->sessions = std::make_unique<SessionManager>(context->options);
  context->service = std::move(service);
  context->tokens = tokens ? std::move(tokens) : std::make_shared<const TokenStore>();
  context->hub = std::move(hub);
  context->logger =
      logger ? std::move(logger) : std::make_shared<spdlog::logger>("protocol", std::make_shared<spdlog::sinks::null_sink_mt>());
  impl_ = std::make_shared<Impl>(io, std::move(context));
}

Server::~Server() { stop(); }

void Server::start() {
  const ServerOptions& options = impl_->context_->options;
  beast::error_code ec;
  const auto address = net::ip::make_address(options.address, ec);
  if (ec) throw std::system_error(ec, "listen address '" + options.address + "'");
  const tcp::endpoint endpoint(address, options.port);
  const std::string where = options.address + ":" + std::to_string(options.port);
  auto& acceptor = impl_->acceptor_;
  acceptor.open(endpoint.protocol(), ec);
  if (!ec) acceptor.set_option(net::socket_base::reuse_address(true), ec);
  if (!ec) acceptor.bind(endpoint, ec);
  if (!ec) acceptor.listen(net::socket_base::max_listen_connections, ec);
  if (ec) throw std::system_error(ec, "cannot listen on " + where);
  impl_->context_->logger->info("serving the API on http://{}:{}", options.address, port());
  impl_->do_accept();
}

std::uint16_t Server::port() const {
  beast::error_code ec;
  const auto endpoint = impl_->acceptor_.local_endpoint(ec);
  return ec ? 0 : endpoint.port();
}

void Server::stop() {
  if (!impl_) return;
  net::post(impl_->acceptor_.get_executor(), [impl = impl_] {
    beast::error_code ignored;
    impl->acceptor_.close(ignored);
    impl->retry_.cancel();
  });
  impl_->context_->sessions->close_all();
}

std::size_t Server::connection_count() const { return impl_->context_->sessions->size(); }

}  // namespace lamina::protocol
