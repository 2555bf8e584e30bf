// Fuzzes request parsing, routing, authorization and body validation, no
// sockets: the bytes go through the server's request parser (with its
// default limits) and, when they form a request, through route(); they are also fed
// as the JSON body of POST /api/v1/scan to reach parse_plan_request() directly.
// Invariants: route() never throws, always answers a known status with a body,
// and never lets a viewer or an unknown token reach a POST action.

#include <cstdint>
#include <string_view>

#include <boost/beast/core/buffers_to_string.hpp>
#include <boost/beast/http.hpp>

#include "protocol/request_parser.hpp"
#include "protocol/router.hpp"
#include "protocol/scan_service.hpp"
#include "protocol/sha256.hpp"
#include "protocol/tokens.hpp"
#include "tests/fuzz/counting_service.hpp"

namespace {

using namespace lamina::protocol;

const TokenStore& tokens() {
  static const TokenStore store =
      TokenStore::parse("viewer " + sha256_hex("viewer-token") + "\noperator " + sha256_hex("operator-token") + "\n");
  return store;
}

void check(const Response& response) {
  static constexpr int k_known[] = {200, 202, 304, 400, 401, 403, 404, 405, 409, 413, 422, 426, 431, 500, 503};
  bool known = false;
  for (int status : k_known) known = known || response.status == status;
  if (!known || !response.body) __builtin_trap();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  namespace http = boost::beast::http;
  const std::string_view bytes(reinterpret_cast<const char*>(data), size);

  // The server's own parser, with the server's default limits.
  lamina::protocol::detail::RequestParser parser(16 * 1024, 1 << 20);
  parser.eager(true);
  boost::beast::error_code ec;
  std::size_t used = 0;
  while (used < bytes.size() && !parser.is_done()) {
    const std::size_t n = parser.put(boost::asio::buffer(bytes.data() + used, bytes.size() - used), ec);
    if (ec == http::error::need_more) break;
    if (ec || n == 0) break;
    used += n;
  }
  if (!ec && parser.is_done()) {
    auto& message = parser.get();
    Request request;
    request.method = std::string(message.method_string());
    request.target = std::string(message.target());
    request.authorization = std::string(message[http::field::authorization]);
    request.if_none_match = std::string(message[http::field::if_none_match]);
    request.body = message.body();
    lamina::fuzz::CountingService service;
    const Response response = route(request, service, tokens());
    check(response);
    std::string token = request.authorization.size() > 7 ? request.authorization.substr(7) : "";
    while (!token.empty() && token.back() == ' ') token.pop_back();
    const bool operator_token = tokens().role_of(token) == Role::operator_;
    if (service.actions > 0 && !operator_token) __builtin_trap();  // only operators move the machine
  }

  lamina::fuzz::CountingService service;
  const Response scan = route(Request{"POST", "/api/v1/scan", "Bearer operator-token", {}, std::string(bytes)}, service,
                              tokens());
  check(scan);
  if (scan.status == 202 && service.actions != 1) __builtin_trap();
  const Response viewer = route(Request{"POST", "/api/v1/scan", "Bearer viewer-token", {}, std::string(bytes)}, service,
                                tokens());
  if (viewer.status != 403) __builtin_trap();
  return 0;
}
