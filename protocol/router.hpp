#pragma once
// Routing of the HTTP API (DESIGN.md section 4.3) as a pure function: a
// request in, a response out, no sockets. The sessions call it; so do the
// unit tests and the fuzzer.

#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "protocol/role.hpp"

namespace lamina::protocol {

class ScanService;
class TokenStore;

/// The parts of an HTTP request the API looks at.
struct Request {
  std::string method;         ///< "GET", "POST", ...
  std::string target;         ///< path and query, e.g. "/api/v1/mesh?format=stl"
  std::string authorization;  ///< the Authorization header, empty when absent
  std::string if_none_match;  ///< the If-None-Match header, empty when absent
  std::string body;
};

struct Response {
  int status = 200;
  std::string content_type = "application/json";
  std::vector<std::pair<std::string, std::string>> headers;  ///< extra headers
  std::shared_ptr<const std::string> body;                    ///< never null
};

/// A JSON error body: {"error": kind, "message": ..., ["field": ...]}.
Response error_response(int status, std::string_view kind, std::string_view message,
                        std::string_view field = {});

/// Outcome of the authorization step, shared with the WebSocket upgrade.
struct AuthDecision {
  std::optional<Response> refusal;  ///< 401/403 when refused
  std::optional<Role> role;
};
/// Checks the bearer token against `tokens` for an endpoint needing `required`.
AuthDecision authorize(std::string_view authorization_header, const TokenStore& tokens, Role required);

/// Role needed for `method` on the API: operator for POST, viewer otherwise.
Role required_role(std::string_view method);

/// Splits "path?query" and returns the query value of `key` (percent-decoded).
std::optional<std::string> query_value(std::string_view target, std::string_view key);
std::string_view path_of(std::string_view target);

/// Whether `path` is the event stream (served by the WebSocket session).
bool is_events_path(std::string_view path);

/// Authorizes and serves one request. Never throws.
Response route(const Request& request, ScanService& service, const TokenStore& tokens);

}  // namespace lamina::protocol
