#pragma once
// Private to protocol/: the pieces the sessions share. Includes Beast; only
// server.cpp, session_manager.cpp, http_session.cpp and websocket_session.cpp
// include it.

#include <cstdint>
#include <map>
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
#include "protocol/role.hpp"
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

/// The live sessions and the connection budgets (ServerOptions): every
/// connection is admitted as a stranger (no valid token yet); its first
/// request with a valid token promotes it into its role's budget.
///
///   accept ─► admit ─► stranger ──valid viewer token──► viewer   (max_connections, per address)
///               │          └──────valid operator token─► operator (max_operator_connections)
///               └─ strangers full: close the oldest stranger of the address holding the most,
///                  one that trickles a header before one that has sent nothing yet
class SessionManager {
 public:
  explicit SessionManager(const ServerOptions& options);

  /// A new connection from `address`. Closes (outside the lock) the strangers
  /// that make room for it; returns how many.
  /// `whole`: a whole request header was already waiting on the socket when
  /// it was accepted (peeked): it is closed to make room only when every
  /// other stranger is one too, since its first read promotes or refuses it.
  std::size_t admit(const std::shared_ptr<Session>& session, const std::string& address, bool whole = false);
  /// The session's request showed a valid token of `role`. False when that
  /// budget (or, for a viewer, its address's) is full: answer 503 and close.
  /// A session never moves down (an operator's later request without a
  /// token stays in the operators' budget).
  bool promote(Session* session, Role role);
  /// The role whose budget holds `session`; nullopt: a stranger (or unknown).
  std::optional<Role> role_of(Session* session) const;
  /// The WebSocket session takes over the upgraded HTTP session's place.
  /// The stranger `session` has sent its first bytes: when strangers are
  /// full, it goes before those that have sent nothing yet.
  void heard(Session* session);
  void replace(Session* old_session, const std::shared_ptr<Session>& new_session);
  void remove(Session* session);
  std::size_t size() const;
  struct Counts {
    std::size_t strangers = 0, viewers = 0, operators = 0;
  };
  Counts counts() const;
  void close_all();

 private:
  enum class Kind { stranger, viewer, operator_ };
  struct Entry {
    std::weak_ptr<Session> session;
    std::string address;
    Kind kind = Kind::stranger;
    std::uint64_t order = 0;  ///< admission order: the oldest stranger goes first
    bool heard = false;       ///< a stranger that has sent bytes, yet no whole header
    bool whole = false;       ///< a whole header was waiting when it was accepted
  };
  struct PerAddress {
    std::size_t strangers = 0, viewers = 0;
  };
  /// Drops `it` from the books; the caller closes the session.
  std::shared_ptr<Session> evict_locked(std::unordered_map<Session*, Entry>::iterator it);
  void uncount_locked(const Entry& entry);
  /// The oldest stranger from `address` (from anywhere when empty) that has
  /// sent part of a header; failing that, the oldest that has sent nothing.
  std::unordered_map<Session*, Entry>::iterator oldest_stranger_locked(const std::string& address);

  const std::size_t max_viewers_, max_operators_, max_strangers_, max_per_address_;
  mutable std::mutex mutex_;
  std::unordered_map<Session*, Entry> sessions_;
  std::map<std::uint64_t, Session*> strangers_;  ///< by admission order
  std::unordered_map<std::string, PerAddress> addresses_;
  Counts counts_;
  std::uint64_t next_order_ = 0;
};

/// What every session needs; shared so a session may outlive the Server object.
struct ServerContext {
  ServerOptions options;
  std::shared_ptr<ScanService> service;
  std::shared_ptr<const TokenStore> tokens;
  std::shared_ptr<EventHub> hub;
  std::shared_ptr<spdlog::logger> logger;
  std::unique_ptr<SessionManager> sessions;
};

/// Starts serving HTTP on an accepted socket (admitted as a stranger).
void start_http_session(net::ip::tcp::socket socket, std::shared_ptr<ServerContext> context);
/// The same for a connection whose client address is already known (the
/// fuzz target serves one end of a socket pair).
void start_http_session(net::ip::tcp::socket socket, std::shared_ptr<ServerContext> context, std::string address);

/// Takes over an upgraded connection and serves the event stream, in the
/// place of `http_session` in the budgets.
void start_websocket_session(beast::tcp_stream stream, http::request<http::string_body> request,
                             std::optional<std::uint64_t> since, std::shared_ptr<ServerContext> context,
                             Session* http_session);

}  // namespace lamina::protocol::detail
