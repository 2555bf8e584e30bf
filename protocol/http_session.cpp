// One HTTP connection: read a request under the header/body deadlines and
// size limits, authorize, route, write, repeat while keep-alive; hand an
// upgrade to /api/v1/events over to the WebSocket session.

#include <array>
#include <algorithm>
#include <charconv>

#include "protocol/request_parser.hpp"
#include "protocol/router.hpp"
#include "protocol/server_internal.hpp"

namespace lamina::protocol::detail {

namespace {

using tcp = net::ip::tcp;

class HttpSession : public Session, public std::enable_shared_from_this<HttpSession> {
 public:
  HttpSession(tcp::socket socket, std::shared_ptr<ServerContext> context)
      : stream_(std::move(socket)),
        executor_(stream_.get_executor()),
        buffer_(request_buffer_limit(context->options.max_header_bytes)),
        context_(std::move(context)) {}

  ~HttpSession() override { context_->sessions->remove(this); }

  void run() {
    net::dispatch(executor_, beast::bind_front_handler(&HttpSession::read_header, shared_from_this()));
  }

  void close() override {
    // Not stream_.get_executor(): after an upgrade stream_ is moved-from.
    net::post(executor_, [self = shared_from_this()] {
      if (!self->upgraded_) self->stream_.close();
    });
  }

 private:
  void read_header() {
    parser_.emplace(context_->options.max_header_bytes, context_->options.max_body_bytes);
    // One deadline for the whole header: a client trickling a byte a minute
    // is closed when it expires, however many bytes it sent. A connection
    // that has shown no valid token gets the short one, kept alive or not.
    const bool trusted = context_->sessions->role_of(this).has_value();
    stream_.expires_after(trusted && !first_request_ ? context_->options.idle_timeout : context_->options.header_timeout);
    if (!trusted && first_request_ && buffer_.size() == 0) return read_first_bytes();
    read_rest_of_header();
  }

  /// A new connection's first bytes, read on their own so that the budgets
  /// know it has spoken: when strangers are full, one that sent part of a
  /// header and no more goes before one just accepted, whose first read may
  /// well hold a whole request (the operator's).
  void read_first_bytes() {
    const std::size_t room = std::min<std::size_t>(4096, buffer_.max_size() - buffer_.size());
    stream_.async_read_some(buffer_.prepare(room), [self = shared_from_this()](beast::error_code ec, std::size_t n) {
      self->buffer_.commit(n);
      if (ec == net::error::eof && n == 0) return self->shutdown();
      if (ec == beast::error::timeout) {
        self->context_->logger->debug("closing a connection: no complete request header in time");
        return self->shutdown();
      }
      if (ec) return self->shutdown();
      self->parse_first_bytes();
    });
  }

  /// What the first read brought, parsed at once: a request whose header
  /// came whole (the operator's, typically) is authorized, and promoted out
  /// of the strangers' budget, in this same handler. Read asynchronously,
  /// it would wait one more turn of the loop as the oldest stranger that
  /// has spoken: the first to be closed when a reconnecting crowd is
  /// admitted meanwhile.
  void parse_first_bytes() {
    beast::error_code ec;
    const std::size_t used = parser_->put(buffer_.data(), ec);
    buffer_.consume(used);
    if (ec == http::error::need_more) {
      context_->sessions->heard(this);
      return read_rest_of_header();
    }
    on_header(ec, used);
    // Promoted or answered by now; a stranger still (a request without a
    // token, its body to come) is one that has spoken, no longer protected.
    context_->sessions->heard(this);
  }

  void read_rest_of_header() {
    http::async_read_header(stream_, buffer_, *parser_,
                            beast::bind_front_handler(&HttpSession::on_header, shared_from_this()));
  }

  void on_header(beast::error_code ec, std::size_t) {
    if (ec == http::error::end_of_stream || ec == net::error::operation_aborted) return shutdown();
    if (ec == beast::error::timeout) {
      context_->logger->debug("closing a connection: no complete request header in time");
      return shutdown();
    }
    if (ec == http::error::body_limit)  // a Content-Length over the limit fails at the header
      return refuse(error_response(413, "body_too_large",
                                   "the body is over the limit of " + std::to_string(context_->options.max_body_bytes) +
                                       " bytes",
                                   "body"));
    if (ec == http::error::header_limit || ec == http::error::buffer_overflow) {
      if (parser_->refusal() == ParseRefusal::field_too_large)
        return refuse(error_response(431, "header_too_large",
                                     "a header field is over " + std::to_string(k_max_field_bytes) + " bytes"));
      return refuse(error_response(431, "header_too_large",
                                   "the request header is over the limit of " +
                                       std::to_string(context_->options.max_header_bytes) + " bytes"));
    }
    if (ec == http::error::bad_transfer_encoding) return refuse(bad_transfer_encoding());
    if (ec) {
      if (buffer_.size() == 0 && ec == net::error::eof) return shutdown();
      return refuse(error_response(400, "bad_request", "malformed HTTP request: " + ec.message()));
    }
    auto& request = parser_->get();
    const std::string target(request.target());
    const std::string_view path = path_of(target);

    if (websocket::is_upgrade(request)) return upgrade(target);

    // Unknown tokens are refused before a body is read at all.
    const AuthDecision decision = authorize(header(http::field::authorization),
                                            *context_->tokens, Role::viewer);
    if (decision.refusal && decision.refusal->status == 401 && path.starts_with("/api/"))
      return refuse(*decision.refusal);
    if (decision.role && !context_->sessions->promote(this, *decision.role)) return refuse(over_budget(*decision.role));

    if (const auto length = parser_->content_length(); length && *length > context_->options.max_body_bytes)
      return refuse(error_response(413, "body_too_large",
                                   "the body is over the limit of " + std::to_string(context_->options.max_body_bytes) +
                                       " bytes",
                                   "body"));
    if (parser_->is_done()) return serve();

    stream_.expires_after(context_->options.body_timeout);
    if (beast::iequals(header(http::field::expect), "100-continue")) {
      auto interim = std::make_shared<http::response<http::empty_body>>(http::status::continue_, request.version());
      http::async_write(stream_, *interim, [self = shared_from_this(), interim](beast::error_code write_ec, std::size_t) {
        if (write_ec) return self->shutdown();
        self->read_body();
      });
      return;
    }
    read_body();
  }

  void read_body() {
    http::async_read(stream_, buffer_, *parser_, beast::bind_front_handler(&HttpSession::on_body, shared_from_this()));
  }

  void on_body(beast::error_code ec, std::size_t) {
    if (ec == http::error::body_limit)
      return refuse(error_response(413, "body_too_large", "the body is over the limit", "body"));
    if (ec == http::error::header_limit || ec == http::error::buffer_overflow)
      return refuse(error_response(431, "trailer_too_large",
                                   "the chunked trailer (or a chunk header) is over the limit of " +
                                       std::to_string(context_->options.max_header_bytes) + " bytes"));
    if (ec == http::error::bad_transfer_encoding) return refuse(bad_transfer_encoding());
    if (ec == beast::error::timeout) {
      context_->logger->debug("closing a connection: the request body did not arrive in time");
      return shutdown();
    }
    if (ec) return refuse(error_response(400, "bad_request", "malformed HTTP body: " + ec.message()));
    serve();
  }

  void serve() {
    auto& request = parser_->get();
    Request plain;
    plain.method = std::string(request.method_string());
    plain.target = std::string(request.target());
    plain.authorization = header(http::field::authorization);
    plain.if_none_match = header(http::field::if_none_match);
    plain.body = std::move(request.body());
    Response response = route(plain, *context_->service, *context_->tokens);
    // Path only: the query may carry nothing secret today, but keep logs lean.
    context_->logger->debug("{} {} -> {}", plain.method, path_of(plain.target), response.status);
    write(std::move(response), request.keep_alive());
  }

  void upgrade(const std::string& target) {
    const std::string_view path = path_of(target);
    if (!is_events_path(path))
      return refuse(error_response(404, "not_found", "only /api/v1/events is a WebSocket"));
    // Browsers cannot set Authorization on a WebSocket: they offer the token
    // as a subprotocol "bearer.<token>" beside "lamina.events.v1".
    std::string authorization = header(http::field::authorization);
    if (authorization.empty()) authorization = bearer_from_subprotocols(header(http::field::sec_websocket_protocol));
    AuthDecision decision = authorize(authorization, *context_->tokens, Role::viewer);
    if (decision.refusal) return refuse(std::move(*decision.refusal));
    if (!context_->sessions->promote(this, *decision.role)) return refuse(over_budget(*decision.role));
    std::optional<std::uint64_t> since;
    if (const auto text = query_value(target, "since")) {
      std::uint64_t value = 0;
      const auto [end, error] = std::from_chars(text->data(), text->data() + text->size(), value);
      if (text->empty() || error != std::errc{} || end != text->data() + text->size())
        return refuse(error_response(400, "bad_request", "since must be a non-negative integer", "since"));
      since = value;
    }
    stream_.expires_never();
    upgraded_ = true;
    start_websocket_session(std::move(stream_), parser_->release(), since, context_, this);
  }

  Response over_budget(Role role) const {
    const std::size_t budget = role == Role::operator_ ? context_->options.max_operator_connections
                                                       : context_->options.max_connections;
    auto busy = error_response(503, "unavailable",
                               std::string("too many ") + to_string(role) + " connections (" + std::to_string(budget) +
                                   "), retry shortly");
    busy.headers.emplace_back("Retry-After", "1");
    return busy;
  }

  static Response bad_transfer_encoding() {
    return error_response(400, "bad_request",
                          "unsupported Transfer-Encoding: send the body with Content-Length or as exactly 'chunked'",
                          "Transfer-Encoding");
  }

  static std::string bearer_from_subprotocols(std::string_view offered) {
    constexpr std::string_view k_prefix = "bearer.";
    while (!offered.empty()) {
      const auto comma = offered.find(',');
      std::string_view item = offered.substr(0, comma);
      offered = comma == std::string_view::npos ? std::string_view{} : offered.substr(comma + 1);
      while (!item.empty() && item.front() == ' ') item.remove_prefix(1);
      while (!item.empty() && item.back() == ' ') item.remove_suffix(1);
      if (item.starts_with(k_prefix)) return "Bearer " + std::string(item.substr(k_prefix.size()));
    }
    return {};
  }

  std::string header(http::field field) const {
    const auto& request = parser_->get();
    const auto it = request.find(field);
    return it == request.end() ? std::string{} : std::string(it->value());
  }

  /// Answers and closes: after a refused or broken request the rest of the
  /// stream cannot be trusted to start at a message boundary.
  void refuse(Response response) {
    refused_ = true;
    write(std::move(response), false);
  }

  void write(Response response, bool keep_alive) {
    try {
      prepare(std::move(response), keep_alive);
    } catch (const std::exception& error) {
      // A header Beast cannot hold (std::length_error): never out of the handler.
      context_->logger->error("cannot build a response: {}", error.what());
      refused_ = true;
      keep_alive = false;
      prepare(error_response(500, "internal", "the response could not be built"), false);
    }
    keep_alive_ = keep_alive;
    stream_.expires_after(context_->options.write_timeout);
    http::async_write(stream_, *response_, beast::bind_front_handler(&HttpSession::on_write, shared_from_this()));
  }

  void prepare(Response response, bool keep_alive) {
    body_ = std::move(response.body);
    if (!body_) body_ = std::make_shared<const std::string>();
    response_.emplace();
    response_->result(static_cast<unsigned>(response.status));
    response_->version(11);
    response_->set(http::field::server, "laminad");
    if (!response.content_type.empty()) response_->set(http::field::content_type, response.content_type);
    for (const auto& [name, value] : response.headers) response_->set(name, value);
    response_->body() = http::span_body<const char>::value_type(body_->data(), body_->size());
    response_->keep_alive(keep_alive);
    if (response.status != 304) response_->prepare_payload();
  }

  void on_write(beast::error_code ec, std::size_t) {
    response_.reset();
    body_.reset();
    if (ec) return shutdown();
    if (refused_) return linger();
    if (!keep_alive_) return shutdown();
    first_request_ = false;
    read_header();
  }

  /// After a refusal the client may still be sending (an oversized body):
  /// stop sending, then read and discard for a moment so that closing does
  /// not reset the connection before the client has read our answer.
  void linger() {
    beast::error_code ignored;
    stream_.socket().shutdown(tcp::socket::shutdown_send, ignored);
    stream_.expires_after(std::chrono::milliseconds(500));
    discard_.resize(16 * 1024);
    stream_.async_read_some(net::buffer(discard_), [self = shared_from_this()](beast::error_code ec, std::size_t n) {
      self->lingered_bytes_ += n;
      if (ec || self->lingered_bytes_ > 4 * self->context_->options.max_body_bytes) return self->stream_.close();
      self->linger_more();
    });
  }
  void linger_more() {
    stream_.async_read_some(net::buffer(discard_), [self = shared_from_this()](beast::error_code ec, std::size_t n) {
      self->lingered_bytes_ += n;
      if (ec || self->lingered_bytes_ > 4 * self->context_->options.max_body_bytes) return self->stream_.close();
      self->linger_more();
    });
  }

  void shutdown() {
    beast::error_code ignored;
    stream_.socket().shutdown(tcp::socket::shutdown_send, ignored);
    stream_.close();
  }

  beast::tcp_stream stream_;
  const beast::tcp_stream::executor_type executor_;  ///< the connection's strand
  beast::flat_buffer buffer_;
  std::shared_ptr<ServerContext> context_;
  std::optional<RequestParser> parser_;
  std::optional<http::response<http::span_body<const char>>> response_;
  std::shared_ptr<const std::string> body_;  ///< keeps the span's bytes alive during the write
  std::vector<char> discard_;
  std::size_t lingered_bytes_ = 0;
  bool refused_ = false;
  bool keep_alive_ = false;
  bool first_request_ = true;
  bool upgraded_ = false;  ///< strand only: stream_ now belongs to a WebSocket session
};

}  // namespace

void start_http_session(net::ip::tcp::socket socket, std::shared_ptr<ServerContext> context) {
  beast::error_code ec;
  const auto peer = socket.remote_endpoint(ec);
  if (ec) return;  // gone before we looked: the socket closes with it
  std::string address;
  try {
    address = peer.address().to_string();
  } catch (const std::exception&) {
    address = "?";
  }
  start_http_session(std::move(socket), std::move(context), std::move(address));
}

void start_http_session(net::ip::tcp::socket socket, std::shared_ptr<ServerContext> context, std::string address) {
  // A whole request header already waiting (peeked, nothing consumed): an
  // operator's request comes whole within a round trip, a crowd's trickle
  // does not; the budgets keep such a connection until its first read.
  bool whole = false;
  {
    std::array<char, 4096> peek{};
    beast::error_code ec;
    socket.non_blocking(true, ec);
    const std::size_t n = ec ? 0 : socket.receive(net::buffer(peek), net::socket_base::message_peek, ec);
    if (!ec) whole = std::string_view(peek.data(), n).find("\r\n\r\n") != std::string_view::npos;
    socket.non_blocking(false, ec);
  }
  auto session = std::make_shared<HttpSession>(std::move(socket), context);
  if (const std::size_t closed = context->sessions->admit(session, address, whole); closed > 0)
    context->logger->debug("{} unauthenticated connection(s) closed to admit one from {}", closed, address);
  session->run();
}

}  // namespace lamina::protocol::detail
