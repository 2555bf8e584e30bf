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
  std::chrono::milliseconds header_timeout{10'000};  ///< a new connection must send its full header by then
  std::chrono::milliseconds body_timeout{30'000};    ///< full body after the header
  std::chrono::milliseconds idle_timeout{60'000};    ///< keep-alive wait for the next request's full header
  std::chrono::milliseconds write_timeout{60'000};   ///< to write one response (a slow mesh reader)
  std::size_t max_connections = 256;          ///< HTTP + WebSocket; beyond, 503 and close

  std::size_t ws_queue_events = 1024;                  ///< per-client backlog; a full queue drops the client
  std::chrono::milliseconds ws_idle_timeout{60'000};   ///< no traffic (pings answered) for this long: closed
  std::size_t ws_max_incoming_bytes = 4096;            ///< clients only send control frames
};

}  // namespace lamina::protocol
