#pragma once
// Limits and addresses of the HTTP/WebSocket server. The daemon maps config
// keys onto these (proposed under [http] in the config); defaults are safe for
// a machine on a shop-floor network.

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <string>

namespace lamina::protocol {

struct ServerOptions {
  std::string address = "127.0.0.1";  ///< loopback unless told otherwise
  std::uint16_t port = 8470;          ///< 0: pick an ephemeral port (tests)

  std::size_t max_body_bytes = 1 << 20;       ///< request body; larger is 413
  std::uint32_t max_header_bytes = 16 * 1024; ///< request line + headers; larger is 431
  /// A connection that has shown no valid token yet (every new one) must
  /// send its whole request header within this time, and so must such a
  /// connection kept alive between requests.
  std::chrono::milliseconds header_timeout{3'000};
  std::chrono::milliseconds body_timeout{30'000};    ///< full body after the header
  std::chrono::milliseconds idle_timeout{60'000};    ///< keep-alive wait for the next request's full header, after a valid token
  std::chrono::milliseconds write_timeout{60'000};   ///< to write one response (a slow mesh reader)

  // Connection budgets. Every connection starts unauthenticated; its first
  // request with a valid token moves it into its role's budget, where it
  // stays. Operators have a budget of their own that viewers and strangers
  // never use, so scan/abort, machine/stop and status get through whatever
  // the others hold.
  std::size_t max_connections = 64;                   ///< viewer connections (HTTP and WebSocket); beyond, 503
  std::size_t max_operator_connections = 8;           ///< reserved for operator tokens; beyond, 503
  /// Connections that have shown no valid token yet. When full, a new
  /// connection closes the oldest of the address that holds the most.
  std::size_t max_unauthenticated_connections = 32;
  /// Viewer and unauthenticated connections from one client address; a new
  /// one beyond it closes that address's oldest unauthenticated one, a
  /// viewer beyond it gets 503. Operators are not held to it.
  std::size_t max_connections_per_address = 32;

  std::size_t ws_queue_events = 1024;                  ///< per-client backlog; a full queue drops the client
  std::chrono::milliseconds ws_idle_timeout{60'000};   ///< no traffic (pings answered) for this long: closed
  std::size_t ws_max_incoming_bytes = 4096;            ///< clients only send control frames
};

}  // namespace lamina::protocol
