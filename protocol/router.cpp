#include "protocol/router.hpp"

#include "protocol/view/assets.hpp"

#include <charconv>
#include <exception>

#include <nlohmann/json.hpp>

#include "protocol/plan_validation.hpp"
#include "protocol/scan_service.hpp"
#include "protocol/tokens.hpp"

namespace lamina::protocol {

namespace {

using nlohmann::json;

constexpr std::string_view k_prefix = "/api/v1";

Response json_response(int status, const json& body) {
  Response response;
  response.status = status;
  response.body = std::make_shared<const std::string>(body.dump(-1, ' ', false, json::error_handler_t::replace));
  return response;
}

Response from_error(const ServiceError& error) {
  return error_response(to_http_status(error.kind), to_string(error.kind), error.message, error.field);
}

template <class T>
Response json_or_error(const Result<T>& result) {
  if (!result) return from_error(result.error());
  return json_response(200, result.value());
}

Response accepted(const Result<void>& result, std::string_view action) {
  if (!result) return from_error(result.error());
  return json_response(200, json{{"ok", true}, {"action", action}});
}

Response method_not_allowed(std::string_view allowed) {
  Response response = error_response(405, "method_not_allowed", "this endpoint accepts " + std::string(allowed));
  response.headers.emplace_back("Allow", std::string(allowed));
  return response;
}

std::string etag_of(std::uint64_t revision, MeshFormat format) {
  // Appended piece by piece: "\"" + std::string&& makes GCC 12 -O3 warn
  // (-Wrestrict, a false positive, GCC bug 105329).
  std::string tag = "\"";
  tag += std::to_string(revision);
  tag += '-';
  tag += to_string(format);
  tag += '"';
  return tag;
}

/// If-None-Match may list several tags or "*"; weak tags compare too.
bool etag_matches(std::string_view header, std::string_view etag) {
  while (!header.empty()) {
    const std::size_t comma = header.find(',');
    std::string_view tag = header.substr(0, comma);
    header = comma == std::string_view::npos ? std::string_view{} : header.substr(comma + 1);
    while (!tag.empty() && (tag.front() == ' ' || tag.front() == '\t')) tag.remove_prefix(1);
    while (!tag.empty() && (tag.back() == ' ' || tag.back() == '\t')) tag.remove_suffix(1);
    if (tag.starts_with("W/")) tag.remove_prefix(2);
    if (tag == "*" || tag == etag) return true;
  }
  return false;
}

bool is_blank(std::string_view body) {
  return body.find_first_not_of(" \t\r\n") == std::string_view::npos;
}

/// Control endpoints take no parameters: an empty body or {}.
std::optional<Response> check_empty_body(const Request& request) {
  if (is_blank(request.body)) return std::nullopt;
  const json body = json::parse(request.body, nullptr, false);
  if (body.is_discarded()) return error_response(400, "bad_request", "the body is not valid JSON", "body");
  if (!body.is_object()) return error_response(400, "bad_request", "the body must be empty or {}", "body");
  if (!body.empty())
    return error_response(400, "bad_request", "unknown field: this endpoint takes no parameters",
                          body.items().begin().key());
  return std::nullopt;
}

Response serve_mesh(const Request& request, ScanService& service) {
  MeshFormat format = MeshFormat::ply;
  if (const auto text = query_value(request.target, "format")) {
    const auto parsed = parse_mesh_format(*text);
    if (!parsed) return error_response(400, "bad_request", "format must be one of ply, stl, obj, off", "format");
    format = *parsed;
  }
  if (!request.if_none_match.empty()) {
    const std::uint64_t revision = service.mesh_revision();
    if (revision != 0 && etag_matches(request.if_none_match, etag_of(revision, format))) {
      Response response;
      response.status = 304;
      response.content_type.clear();
      response.headers = {{"ETag", etag_of(revision, format)}, {"X-Lamina-Revision", std::to_string(revision)}};
      response.body = std::make_shared<const std::string>();
      return response;
    }
  }
  auto mesh = service.mesh(format);
  if (!mesh) return from_error(mesh.error());
  EncodedMesh encoded = std::move(mesh).value();
  if (!encoded.bytes) return error_response(500, "internal", "the service returned no mesh bytes");
  if (etag_matches(request.if_none_match, etag_of(encoded.revision, format))) {
    Response response;
    response.status = 304;
    response.content_type.clear();
    response.headers = {{"ETag", etag_of(encoded.revision, format)},
                        {"X-Lamina-Revision", std::to_string(encoded.revision)}};
    response.body = std::make_shared<const std::string>();
    return response;
  }
  Response response;
  response.content_type = content_type(format);
  response.headers = {{"ETag", etag_of(encoded.revision, format)},
                      {"X-Lamina-Revision", std::to_string(encoded.revision)},
                      {"Cache-Control", "no-cache"}};
  response.body = std::move(encoded.bytes);
  return response;
}

Response start_scan(const Request& request, ScanService& service) {
  std::optional<PlanRequest> plan;
  if (!is_blank(request.body)) {
    auto parsed = parse_plan_request(request.body);
    if (const auto* error = std::get_if<FieldError>(&parsed))
      return error_response(400, "bad_request", error->message, error->field);
    plan = std::move(std::get<PlanRequest>(parsed));
  }
  auto scan_id = service.start_scan(plan);
  if (!scan_id) return from_error(scan_id.error());
  return json_response(202, json{{"ok", true}, {"action", "scan"}, {"scan_id", scan_id.value()}});
}

std::optional<std::size_t> parse_index(std::string_view text) {
  std::size_t value = 0;
  if (text.empty() || text.size() > 9) return std::nullopt;
  const auto [end, error] = std::from_chars(text.data(), text.data() + text.size(), value);
  if (error != std::errc{} || end != text.data() + text.size()) return std::nullopt;
  return value;
}

Response dispatch(const Request& request, std::string_view path, ScanService& service) {
  const bool get = request.method == "GET";
  const bool post = request.method == "POST";
  if (path == "/status") {
    if (!get) return method_not_allowed("GET");
    return json_response(200, json(service.status()));
  }
  if (path == "/mesh") {
    if (!get) return method_not_allowed("GET");
    return serve_mesh(request, service);
  }
  if (path == "/levels") {
    if (!get) return method_not_allowed("GET");
    return json_or_error(service.levels());
  }
  if (path.starts_with("/levels/")) {
    if (!get) return method_not_allowed("GET");
    const auto index = parse_index(path.substr(8));
    if (!index) return error_response(400, "bad_request", "the level index must be a non-negative integer", "index");
    return json_or_error(service.level(*index));
  }
  if (path == "/report") {
    if (!get) return method_not_allowed("GET");
    return json_or_error(service.report());
  }
  if (path == "/scan") {
    if (!post) return method_not_allowed("POST");
    return start_scan(request, service);
  }
  struct Control {
    std::string_view path;
    Result<void> (ScanService::*call)();
    std::string_view action;
  };
  static constexpr Control k_controls[] = {
      {"/scan/pause", &ScanService::pause, "pause"},       {"/scan/resume", &ScanService::resume, "resume"},
      {"/scan/abort", &ScanService::abort, "abort"},       {"/machine/home", &ScanService::home, "home"},
      {"/machine/stop", &ScanService::stop_machine, "stop"},
  };
  for (const Control& control : k_controls) {
    if (path != control.path) continue;
    if (!post) return method_not_allowed("POST");
    if (auto refusal = check_empty_body(request)) return *refusal;
    return accepted((service.*control.call)(), control.action);
  }
  if (path == "/events") return error_response(426, "upgrade_required", "the event stream is a WebSocket");
  return error_response(404, "not_found", "no such endpoint");
}

bool is_known_path(std::string_view path) {
  return path == "/status" || path == "/mesh" || path == "/levels" || path.starts_with("/levels/") ||
         path == "/report" || path == "/scan" || path == "/scan/pause" || path == "/scan/resume" ||
         path == "/scan/abort" || path == "/machine/home" || path == "/machine/stop" || path == "/events" ||
         path == "/whoami";
}

int hex_digit(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  return -1;
}

std::string percent_decode(std::string_view text) {
  std::string out;
  out.reserve(text.size());
  for (std::size_t i = 0; i < text.size(); ++i) {
    if (text[i] == '%' && i + 2 < text.size() && hex_digit(text[i + 1]) >= 0 && hex_digit(text[i + 2]) >= 0) {
      out.push_back(static_cast<char>(hex_digit(text[i + 1]) * 16 + hex_digit(text[i + 2])));
      i += 2;
    } else {
      out.push_back(text[i] == '+' ? ' ' : text[i]);
    }
  }
  return out;
}

}  // namespace

namespace {

/// What a client sent comes back in an error only clipped: a field name of
/// a megabyte is not echoed as a megabyte. Cut at a UTF-8 character boundary.
std::string clipped(std::string_view text, std::size_t max_bytes) {
  if (text.size() <= max_bytes) return std::string(text);
  std::size_t cut = max_bytes;
  while (cut > 0 && (static_cast<unsigned char>(text[cut]) & 0xC0) == 0x80) --cut;
  return std::string(text.substr(0, cut)) + "... (" + std::to_string(text.size()) + " bytes)";
}

constexpr std::size_t k_max_echoed_field = 64;
constexpr std::size_t k_max_message = 512;

}  // namespace

Response error_response(int status, std::string_view kind, std::string_view message, std::string_view field) {
  json body = {{"error", kind}, {"message", clipped(message, k_max_message)}};
  if (!field.empty()) body["field"] = clipped(field, k_max_echoed_field);
  return json_response(status, body);
}

Role required_role(std::string_view method) { return method == "POST" ? Role::operator_ : Role::viewer; }

AuthDecision authorize(std::string_view header, const TokenStore& tokens, Role required) {
  AuthDecision decision;
  constexpr std::string_view k_scheme = "Bearer ";
  std::string_view token;
  if (header.size() > k_scheme.size()) {
    // The scheme is case-insensitive (RFC 7235).
    bool scheme_ok = true;
    for (std::size_t i = 0; i < k_scheme.size(); ++i) {
      const char a = static_cast<char>(header[i] | (header[i] >= 'A' && header[i] <= 'Z' ? 0x20 : 0));
      const char b = static_cast<char>(k_scheme[i] | (k_scheme[i] >= 'A' && k_scheme[i] <= 'Z' ? 0x20 : 0));
      scheme_ok = scheme_ok && a == b;
    }
    if (scheme_ok) token = header.substr(k_scheme.size());
    while (!token.empty() && token.back() == ' ') token.remove_suffix(1);
  }
  if (token.empty()) {
    Response refusal = error_response(401, "unauthorized", "send Authorization: Bearer <token>");
    refusal.headers.emplace_back("WWW-Authenticate", "Bearer realm=\"lamina\"");
    decision.refusal = std::move(refusal);
    return decision;
  }
  decision.role = tokens.role_of(token);
  if (!decision.role) {
    Response refusal = error_response(401, "unauthorized", "unknown token");
    refusal.headers.emplace_back("WWW-Authenticate", "Bearer realm=\"lamina\", error=\"invalid_token\"");
    decision.refusal = std::move(refusal);
  } else if (!allows(*decision.role, required)) {
    decision.refusal = error_response(403, "forbidden", std::string("this needs an operator token; yours is ") +
                                                            to_string(*decision.role));
  }
  return decision;
}

std::string_view path_of(std::string_view target) { return target.substr(0, target.find('?')); }

std::optional<std::string> query_value(std::string_view target, std::string_view key) {
  const std::size_t question = target.find('?');
  if (question == std::string_view::npos) return std::nullopt;
  std::string_view query = target.substr(question + 1);
  while (!query.empty()) {
    const std::size_t amp = query.find('&');
    const std::string_view pair = query.substr(0, amp);
    query = amp == std::string_view::npos ? std::string_view{} : query.substr(amp + 1);
    const std::size_t equals = pair.find('=');
    if (percent_decode(pair.substr(0, equals)) == key)
      return equals == std::string_view::npos ? std::string{} : percent_decode(pair.substr(equals + 1));
  }
  return std::nullopt;
}

bool is_events_path(std::string_view path) { return path == "/api/v1/events"; }

Response route(const Request& request, ScanService& service, const TokenStore& tokens) {
  try {
    const std::string_view path = path_of(request.target);
    // The live view's page and assets need no token (its API calls do).
    if (request.method == "GET" && !path.starts_with(k_prefix)) {
      if (const auto asset = view::find_asset(path)) {
        Response response;
        response.content_type = std::string(asset->content_type);
        response.headers.emplace_back("Cache-Control", "no-cache");
        response.body = std::make_shared<const std::string>(asset->bytes);
        return response;
      }
    }
    if (!path.starts_with(k_prefix) || !is_known_path(path.substr(k_prefix.size())))
      return error_response(404, "not_found", "no such endpoint");
    if (request.method != "GET" && request.method != "POST") {
      const std::string_view rest = path.substr(k_prefix.size());
      const bool post_only = rest == "/scan" || rest.starts_with("/scan/") || rest.starts_with("/machine/");
      return method_not_allowed(post_only ? "POST" : "GET");
    }
    // Authenticate before revealing anything, including a 405 of a known path.
    AuthDecision decision = authorize(request.authorization, tokens, required_role(request.method));
    if (decision.refusal) {
      // A viewer sending POST to a GET endpoint: say 405, not 403, so the
      // error names the real mistake.
      if (decision.role && decision.refusal->status == 403) {
        const std::string_view rest = path.substr(k_prefix.size());
        const bool post_endpoint = rest == "/scan" || rest.starts_with("/scan/") || rest.starts_with("/machine/");
        if (!post_endpoint) return method_not_allowed("GET");
      }
      return *decision.refusal;
    }
    if (path.substr(k_prefix.size()) == "/whoami") {
      if (request.method != "GET") return method_not_allowed("GET");
      return json_response(200, nlohmann::json{{"role", to_string(*decision.role)}});
    }
    return dispatch(request, path.substr(k_prefix.size()), service);
  } catch (const std::exception& error) {
    return error_response(500, "internal", error.what());
  }
}

}  // namespace lamina::protocol
