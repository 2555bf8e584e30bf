#pragma once
// A small synchronous client of the API, for laminactl and the tests.
// Beast stays in client.cpp.

#include <chrono>
#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>

namespace lamina::protocol {

/// Where the server is: parsed from "http://host[:port][/prefix]".
struct Endpoint {
  std::string host = "127.0.0.1";
  std::string port = "8470";
  std::string base_path;  ///< prefix before /api/v1, usually empty
};
/// Throws std::invalid_argument naming what is wrong with `url`.
Endpoint parse_url(const std::string& url);

struct ClientOptions {
  Endpoint endpoint;
  std::string token;                       ///< sent as Authorization: Bearer; never printed
  std::chrono::milliseconds timeout{10'000};  ///< connect, and each request
};

/// The server could not be reached, or broke the connection / the protocol.
class ClientError : public std::runtime_error {
 public:
  enum class Kind { unreachable, protocol };
  ClientError(Kind kind, const std::string& message) : std::runtime_error(message), kind_(kind) {}
  Kind kind() const noexcept { return kind_; }

 private:
  Kind kind_;
};

struct HttpReply {
  int status = 0;
  std::string body;
  std::map<std::string, std::string> headers;  ///< names in lowercase
  std::string header(const std::string& lowercase_name) const {
    const auto it = headers.find(lowercase_name);
    return it == headers.end() ? std::string{} : it->second;
  }
};

/// One request on a fresh connection. `path` starts with "/api/v1/".
/// Throws ClientError when the server is unreachable or the reply is broken.
HttpReply http_request(const ClientOptions& options, const std::string& method, const std::string& path,
                       const std::string& body = {}, const std::map<std::string, std::string>& headers = {});

/// The WebSocket event stream, read synchronously.
class EventStream {
 public:
  /// Connects to /api/v1/events[?since=N]. Throws ClientError; when the
  /// server refuses the upgrade, refused_status() tells why (401, 403, ...).
  EventStream(const ClientOptions& options, std::optional<std::uint64_t> since);
  ~EventStream();
  EventStream(const EventStream&) = delete;
  EventStream& operator=(const EventStream&) = delete;

  /// The next event's JSON text; throws ClientError when the stream ends.
  std::string next();
  void close();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// Thrown by EventStream when the server answers the upgrade with an HTTP error.
class UpgradeRefused : public ClientError {
 public:
  UpgradeRefused(int status, const std::string& message) : ClientError(Kind::protocol, message), status_(status) {}
  int status() const noexcept { return status_; }

 private:
  int status_;
};

}  // namespace lamina::protocol
