#pragma once
// The HTTP + WebSocket server of DESIGN.md section 4.3, split the way Asio's
// examples are: Server (acceptor) -> SessionManager (live sessions, cap,
// stop) -> HttpSession / WebSocketSession (each keeps itself alive with
// shared_from_this while an operation is pending). Beast stays in the .cpp files.
//
// The caller owns the io_context and runs it on as many threads as it likes
// (every session works on its own strand).

#include <cstdint>
#include <memory>

#include "protocol/server_options.hpp"

namespace boost::asio {
class io_context;
}
namespace spdlog {
class logger;
}

namespace lamina::protocol {

class EventHub;
class ScanService;
class TokenStore;

class Server {
 public:
  Server(boost::asio::io_context& io, ServerOptions options, std::shared_ptr<ScanService> service,
         std::shared_ptr<const TokenStore> tokens, std::shared_ptr<EventHub> hub,
         std::shared_ptr<spdlog::logger> logger);
  ~Server();
  Server(const Server&) = delete;
  Server& operator=(const Server&) = delete;

  /// Binds and starts accepting. Throws std::system_error naming the address
  /// when it cannot bind.
  void start();
  /// The bound port (useful with options.port = 0).
  std::uint16_t port() const;
  /// Stops accepting and closes every session. Thread-safe; returns at once,
  /// the io_context finishes the closing.
  void stop();
  /// Live HTTP and WebSocket sessions.
  std::size_t connection_count() const;

 private:
  struct Impl;
  std::shared_ptr<Impl> impl_;
};

}  // namespace lamina::protocol
