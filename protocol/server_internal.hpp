#pragma once
// Private to protocol/: the pieces the sessions share. Includes Beast; only
// server.cpp, http_session.cpp and websocket_session.cpp include it.

#include <atomic>
#include <cstdint>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <unordered_map>

#include <boost/asio/strand.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/websocket.hpp>
#include <spdlog/spdlog.h>

#include "protocol/event_hub.hpp"
#include "protocol/scan_service.hpp"
#include "protocol/server_options.hpp"
#include "protocol/tokens.hpp"

namespace lamina::protocol::detail {

namespace beast = boost::beast;
namespace http = boost::beast::http;
namespace websocket = boost::beast::websocket;
namespace net = boost::asio;

/// Something the manager can close on shutdown.
class Session {
 public:
  virtual ~Session() = default;
  /// Closes the connection (posts onto the session's strand; thread-safe).
  virtual void close() = 0;
};

/// The live sessions: counts them for the connection cap, closes them on stop.
class SessionManager {
 public:
  void add(const std::shared_ptr<Session>& session) {
    std::lock_guard lock(mutex_);
    sessions_[session.get()] = session;
  }
  void remove(Session* session) {
    std::lock_guard lock(mutex_);
    sessions_.erase(session);
  }
  std::size_t size() const {
    std::lock_guard lock(mutex_);
    return sessions_.size();
  }
  void close_all() {
    std::unordered_map<Session*, std::weak_ptr<Session>> copy;
    {
      std::lock_guard lock(mutex_);
      copy = sessions_;
    }
    for (auto& [raw, weak] : copy)
      if (auto session = weak.lock()) session->close();
  }

 private:
  mutable std::mutex mutex_;
  std::unordered_map<Session*, std::weak_ptr<Session>> sessions_;
};

/// What every session needs; shared so a session may outlive the Server object.
struct ServerContext {
  ServerOptions options;
  std::shared_ptr<ScanService> service;
  std::shared_ptr<const TokenStore> tokens;
  std::shared_ptr<EventHub> hub;
  std::shared_ptr<spdlog::logger> logger;
  SessionManager sessions;
  std::atomic<std::size_t> busy_sessions{0};  ///< over the cap, being told 503 (not in `sessions`)
};

/// Starts serving HTTP on an accepted socket. `busy`: over the connection cap,
/// the session only answers 503 (after reading the request, so the client
/// sees the answer instead of a reset) and closes.
void start_http_session(net::ip::tcp::socket socket, std::shared_ptr<ServerContext> context, bool busy = false);

/// Takes over an upgraded connection and serves the event stream.
void start_websocket_session(beast::tcp_stream stream, http::request<http::string_body> request,
                             std::optional<std::uint64_t> since, std::shared_ptr<ServerContext> context);

}  // namespace lamina::protocol::detail
