// Fuzzes the HTTP layer as a connection sees it: the server's own sessions
// (HttpSession, the request parser, the connection budgets, the WebSocket
// upgrade and session) serve one end of a socket pair on an io_context
// thread, the input is the byte stream a client sends on the other end.
//
//   input: [request bytes up to and including the first blank line][the rest]
//   An upgrade request gets its 101 (or refusal) before the rest is sent, so
//   that the rest reaches the WebSocket session as frames; otherwise the whole
//   input is sent at once (bodies, chunked bodies with trailers, pipelined
//   requests). Then the client end shuts down its sending side and reads
//   until the server closes.
//
// Invariants: no handler throws (an exception escaping a handler ends the
// io thread and the process: the crash libFuzzer reports); the server closes
// the connection once the client has stopped sending (a hang traps after
// 10 s); every answer is well-formed HTTP with a status the API uses; and
// no action reaches the service without the operator's token in the input.

#include <cstdint>
#include <cstring>
#include <memory>
#include <string>
#include <string_view>
#include <thread>

#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <boost/asio/executor_work_guard.hpp>
#include <boost/asio/io_context.hpp>
#include <boost/beast/http.hpp>
#include <spdlog/sinks/null_sink.h>

#include "protocol/server_internal.hpp"
#include "protocol/sha256.hpp"
#include "tests/fuzz/counting_service.hpp"

namespace {

namespace net = boost::asio;
namespace http = boost::beast::http;
using namespace lamina::protocol;

constexpr std::string_view k_operator = "operator-token";

struct Harness {
  net::io_context io;
  net::executor_work_guard<net::io_context::executor_type> work = net::make_work_guard(io);
  std::shared_ptr<detail::ServerContext> context = std::make_shared<detail::ServerContext>();
  std::shared_ptr<lamina::fuzz::CountingService> service = std::make_shared<lamina::fuzz::CountingService>();
  std::thread thread;

  Harness() {
    ServerOptions& options = context->options;
    options.max_header_bytes = 96 * 1024;  // above Beast's 65,533-byte field: the parser's own check is reachable
    options.max_body_bytes = 16 * 1024;
    options.header_timeout = std::chrono::milliseconds(2000);
    options.body_timeout = std::chrono::milliseconds(2000);
    options.ws_queue_events = 16;
    options.ws_max_incoming_bytes = 1024;
    context->sessions = std::make_unique<detail::SessionManager>(options);
    context->service = service;
    context->tokens = std::make_shared<const TokenStore>(TokenStore::parse(
        "viewer " + sha256_hex("viewer-token") + "\noperator " + sha256_hex(std::string(k_operator)) + "\n"));
    context->hub = std::make_shared<EventHub>(EventHubOptions{.history_events = 8});
    context->hub->publish(EventType::state, {{"state", "idle"}});
    context->logger = std::make_shared<spdlog::logger>("fuzz", std::make_shared<spdlog::sinks::null_sink_mt>());
    thread = std::thread([this] { io.run(); });  // no try: a throwing handler must crash the fuzzer
  }
};

Harness& harness() {
  static Harness* h = new Harness();  // never destroyed: its thread runs to the end of the process
  return *h;
}

void write_all(int fd, std::string_view bytes) {
  while (!bytes.empty()) {
    const ssize_t n = ::send(fd, bytes.data(), bytes.size(), MSG_NOSIGNAL);
    if (n <= 0) return;  // the server closed: the rest is not read, as with a real peer
    bytes.remove_prefix(static_cast<std::size_t>(n));
  }
}

/// Reads what arrives until `done(received)` or the peer closes; false on a 10 s silence.
template <class Done>
bool read_until(int fd, std::string& received, Done done, int timeout_ms = 10'000) {
  char buffer[16 * 1024];
  while (!done(received)) {
    pollfd p{fd, POLLIN, 0};
    if (::poll(&p, 1, timeout_ms) <= 0) return false;
    const ssize_t n = ::recv(fd, buffer, sizeof buffer, 0);
    if (n <= 0) return true;  // closed
    received.append(buffer, static_cast<std::size_t>(n));
  }
  return true;
}

bool known_status(unsigned status) {
  static constexpr unsigned k_known[] = {100, 101, 200, 202, 304, 400, 401, 403, 404, 405, 409,
                                         413, 422, 426, 431, 500, 503};
  for (unsigned known : k_known)
    if (status == known) return true;
  return false;
}

/// Every response in `bytes` parses and has a known status; stops at a 101.
void check_responses(std::string_view bytes) {
  while (!bytes.empty()) {
    http::response_parser<http::string_body> parser;
    parser.body_limit(64 * 1024 * 1024);
    parser.eager(true);
    std::size_t used = 0;
    while (!parser.is_done()) {
      if (used == bytes.size()) __builtin_trap();  // a partial answer
      boost::beast::error_code ec;
      const std::size_t n = parser.put(net::buffer(bytes.data() + used, bytes.size() - used), ec);
      used += n;
      if (ec == http::error::need_more && n > 0) continue;
      if (ec) __builtin_trap();  // a malformed (or partial) answer
    }
    const unsigned status = parser.get().result_int();
    if (!known_status(status)) __builtin_trap();
    if (status == 101) return;  // WebSocket frames follow
    bytes.remove_prefix(used);
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  Harness& h = harness();
  const std::string_view input(reinterpret_cast<const char*>(data), size);
  int fds[2];
  if (::socketpair(AF_UNIX, SOCK_STREAM, 0, fds) != 0) return 0;
  h.service->actions = 0;
  {
    net::ip::tcp::socket server_end(h.io);
    boost::system::error_code ec;
    server_end.assign(net::ip::tcp::v4(), fds[0], ec);
    if (ec) {
      ::close(fds[0]);
      ::close(fds[1]);
      return 0;
    }
    detail::start_http_session(std::move(server_end), h.context, "fuzz-client");
  }
  const int client = fds[1];
  std::string received;

  std::string_view first = input, rest;
  if (const auto blank = input.find("\r\n\r\n"); blank != std::string_view::npos) {
    first = input.substr(0, blank + 4);
    rest = input.substr(blank + 4);
  }
  std::string lowered(first);
  for (char& c : lowered) c = static_cast<char>(c >= 'A' && c <= 'Z' ? c + 32 : c);
  if (!rest.empty() && lowered.find("upgrade") != std::string::npos) {
    write_all(client, first);
    // The answer's header first, so the rest reaches the WebSocket session
    // (a request that waits for a body gets none: the rest goes on after a while).
    (void)read_until(
        client, received, [](const std::string& r) { return r.find("\r\n\r\n") != std::string::npos; }, 300);
    h.context->hub->publish(EventType::warning, {{"message", "fuzz"}});
    write_all(client, rest);
  } else {
    write_all(client, input);
  }
  ::shutdown(client, SHUT_WR);
  if (!read_until(client, received, [](const std::string&) { return false; })) __builtin_trap();  // never closed
  ::close(client);

  check_responses(received);
  const bool operator_token = input.find(k_operator) != std::string_view::npos;
  if (h.service->actions > 0 && !operator_token) __builtin_trap();  // only operators move the machine
  return 0;
}
