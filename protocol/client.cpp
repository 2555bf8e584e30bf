#include "protocol/client.hpp"

#include <boost/asio/connect.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/websocket.hpp>

namespace lamina::protocol {

namespace beast = boost::beast;
namespace http = boost::beast::http;
namespace websocket = boost::beast::websocket;
namespace net = boost::asio;
using tcp = net::ip::tcp;

Endpoint parse_url(const std::string& url) {
  std::string_view rest = url;
  if (rest.starts_with("https://")) throw std::invalid_argument("https is not supported (" + url + "): use http://");
  if (!rest.starts_with("http://")) throw std::invalid_argument("the URL must start with http:// (" + url + ")");
  rest.remove_prefix(7);
  Endpoint endpoint;
  const std::size_t slash = rest.find('/');
  std::string_view authority = rest.substr(0, slash);
  if (slash != std::string_view::npos) {
    endpoint.base_path = std::string(rest.substr(slash));
    while (!endpoint.base_path.empty() && endpoint.base_path.back() == '/') endpoint.base_path.pop_back();
  }
  if (authority.empty()) throw std::invalid_argument("the URL has no host (" + url + ")");
  if (authority.front() == '[') {  // [::1]:8470
    const std::size_t close = authority.find(']');
    if (close == std::string_view::npos) throw std::invalid_argument("bad IPv6 host in " + url);
    endpoint.host = std::string(authority.substr(1, close - 1));
    authority.remove_prefix(close + 1);
    if (!authority.empty()) {
      if (authority.front() != ':') throw std::invalid_argument("bad port in " + url);
      endpoint.port = std::string(authority.substr(1));
    }
  } else {
    const std::size_t colon = authority.find(':');
    endpoint.host = std::string(authority.substr(0, colon));
    if (colon != std::string_view::npos) endpoint.port = std::string(authority.substr(colon + 1));
  }
  if (endpoint.port.empty() || endpoint.port.size() > 5 ||
      endpoint.port.find_first_not_of("0123456789") != std::string::npos || std::stoi(endpoint.port) > 65535)
    throw std::invalid_argument("bad port in " + url);
  return endpoint;
}

namespace {

void connect(beast::tcp_stream& stream, const ClientOptions& options) {
  net::io_context& io = static_cast<net::io_context&>(stream.get_executor().context());
  tcp::resolver resolver(io);
  beast::error_code ec;
  const auto results = resolver.resolve(options.endpoint.host, options.endpoint.port, ec);
  if (ec) throw ClientError(ClientError::Kind::unreachable, "cannot resolve " + options.endpoint.host + ": " + ec.message());
  stream.expires_after(options.timeout);
  stream.async_connect(results, [&ec](beast::error_code connect_ec, const tcp::endpoint&) { ec = connect_ec; });
  io.run();
  io.restart();
  if (ec)
    throw ClientError(ClientError::Kind::unreachable,
                      "cannot connect to " + options.endpoint.host + ":" + options.endpoint.port + ": " + ec.message());
}

/// Runs one async operation to completion on `io` under the stream's deadline.
template <class Start>
beast::error_code run_with_deadline(net::io_context& io, Start start) {
  beast::error_code result;
  start(result);
  io.run();
  io.restart();
  return result;
}

std::string host_header(const Endpoint& endpoint) {
  const bool ipv6 = endpoint.host.find(':') != std::string::npos;
  return (ipv6 ? "[" + endpoint.host + "]" : endpoint.host) + ":" + endpoint.port;
}

}  // namespace

HttpReply http_request(const ClientOptions& options, const std::string& method, const std::string& path,
                       const std::string& body, const std::map<std::string, std::string>& headers) {
  net::io_context io;
  beast::tcp_stream stream(io);
  connect(stream, options);

  http::request<http::string_body> request(http::string_to_verb(method), options.endpoint.base_path + path, 11);
  request.set(http::field::host, host_header(options.endpoint));
  request.set(http::field::user_agent, "laminactl");
  if (!options.token.empty()) request.set(http::field::authorization, "Bearer " + options.token);
  for (const auto& [name, value] : headers) request.set(name, value);
  if (!body.empty()) request.set(http::field::content_type, "application/json");
  request.body() = body;
  request.keep_alive(false);
  request.prepare_payload();

  beast::flat_buffer buffer;
  buffer.reserve(256 * 1024);  // Beast reads up to the free capacity: 512-byte reads otherwise
  http::response_parser<http::string_body> parser;
  parser.body_limit(std::uint64_t{4} << 30);
  stream.expires_after(options.timeout);
  beast::error_code ec = run_with_deadline(io, [&](beast::error_code& out) {
    http::async_write(stream, request, [&](beast::error_code write_ec, std::size_t) {
      if (write_ec) {
        out = write_ec;
        return;
      }
      http::async_read(stream, buffer, parser, [&](beast::error_code read_ec, std::size_t) { out = read_ec; });
    });
  });
  if (ec == beast::error::timeout)
    throw ClientError(ClientError::Kind::unreachable, "no answer from the server within the timeout");
  if (ec) throw ClientError(ClientError::Kind::protocol, "the request failed: " + ec.message());

  auto response = parser.release();
  HttpReply reply;
  reply.status = static_cast<int>(response.result_int());
  reply.body = std::move(response.body());
  for (const auto& field : response) {
    std::string name(field.name_string());
    for (char& c : name) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    reply.headers[name] = std::string(field.value());
  }
  beast::error_code ignored;
  stream.socket().shutdown(tcp::socket::shutdown_both, ignored);
  return reply;
}

struct EventStream::Impl {
  net::io_context io;
  websocket::stream<beast::tcp_stream> ws{io};
  beast::flat_buffer buffer;
};

EventStream::EventStream(const ClientOptions& options, std::optional<std::uint64_t> since) : impl_(std::make_unique<Impl>()) {
  connect(beast::get_lowest_layer(impl_->ws), options);
  beast::get_lowest_layer(impl_->ws).expires_never();
  websocket::stream_base::timeout timeout = websocket::stream_base::timeout::suggested(beast::role_type::client);
  timeout.handshake_timeout = options.timeout;
  impl_->ws.set_option(timeout);
  const std::string token = options.token;
  impl_->ws.set_option(websocket::stream_base::decorator([token](websocket::request_type& request) {
    request.set(http::field::user_agent, "laminactl");
    if (!token.empty()) request.set(http::field::authorization, "Bearer " + token);
  }));
  std::string target = options.endpoint.base_path + "/api/v1/events";
  if (since) target += "?since=" + std::to_string(*since);
  websocket::response_type response;
  // The async handshake: unlike the sync one it hands back the refusal (401, ...).
  beast::error_code ec;
  impl_->ws.async_handshake(response, host_header(options.endpoint), target,
                            [&ec](beast::error_code handshake_ec) { ec = handshake_ec; });
  impl_->io.run();
  impl_->io.restart();
  if (ec == websocket::error::upgrade_declined) {
    throw UpgradeRefused(static_cast<int>(response.result_int()),
                         "the server refused the event stream: " + std::to_string(response.result_int()) + " " +
                             std::string(response.reason()) + (response.body().empty() ? "" : ": " + response.body()));
  }
  if (ec) throw ClientError(ClientError::Kind::protocol, "the event stream handshake failed: " + ec.message());
}

EventStream::~EventStream() = default;

std::string EventStream::next() {
  beast::error_code ec;
  impl_->buffer.consume(impl_->buffer.size());
  impl_->ws.read(impl_->buffer, ec);
  if (ec) throw ClientError(ClientError::Kind::unreachable, "the event stream ended: " + ec.message());
  return beast::buffers_to_string(impl_->buffer.data());
}

void EventStream::close() {
  beast::error_code ignored;
  impl_->ws.close(websocket::close_code::normal, ignored);
}

}  // namespace lamina::protocol
