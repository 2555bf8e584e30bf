#pragma once
// The one interface between the HTTP/WebSocket server and the rest of the
// daemon. protocol/ declares it; daemon/ implements it; tests use a fake.
//
// Threading contract (what the implementation must guarantee):
//  - Every method may be called from any io_context thread, concurrently with
//    itself and with the scan thread. Implementations guard their state with a
//    mutex or publish immutable snapshots; no method may block on motion
//    (start_scan, home, ... begin the action and return).
//  - Methods never throw: failures come back as a ServiceError whose kind
//    maps onto an HTTP status (see to_http_status()).
//  - Progress is pushed into the EventHub (protocol/event_hub.hpp) that the
//    daemon's main hands to both the service and the server.

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

#include <nlohmann/json.hpp>

#include "protocol/plan_validation.hpp"
#include "protocol/status.hpp"

namespace lamina::protocol {

/// Mesh file formats the API serves.
enum class MeshFormat { ply, stl, obj, off };
const char* to_string(MeshFormat format) noexcept;
std::optional<MeshFormat> parse_mesh_format(std::string_view text) noexcept;
/// The Content-Type header of a mesh format.
const char* content_type(MeshFormat format) noexcept;

/// Why the service refused or failed a call. One row per HTTP status it maps to.
enum class ServiceErrorKind {
  invalid_argument,  ///< 400 "bad_request": the request is well-formed but its values are wrong
  not_found,         ///< 404: no such level, no mesh yet, no report yet
  conflict,          ///< 409: not possible in the current state (a scan is already running)
  unprocessable,     ///< 422: the plan is refused (outside the envelope, ...)
  unavailable,       ///< 503: the device is not connected / service shutting down
  internal,          ///< 500: a bug or an unexpected failure
};
const char* to_string(ServiceErrorKind kind) noexcept;
int to_http_status(ServiceErrorKind kind) noexcept;

struct ServiceError {
  ServiceError() = default;
  ServiceError(ServiceErrorKind error_kind, std::string what, std::string at_field = {})
      : kind(error_kind), message(std::move(what)), field(std::move(at_field)) {}
  ServiceErrorKind kind = ServiceErrorKind::internal;
  std::string message;  ///< what happened and what to do; shown to the client
  std::string field;    ///< the request field at fault (a plan's "z_max"), "" when none
};

/// A value or a ServiceError. Result<void> carries only the error.
template <class T>
class Result {
 public:
  Result(T value) : state_(std::move(value)) {}              // NOLINT: implicit on purpose
  Result(ServiceError error) : state_(std::move(error)) {}   // NOLINT
  bool ok() const noexcept { return state_.index() == 0; }
  explicit operator bool() const noexcept { return ok(); }
  const T& value() const& { return std::get<0>(state_); }
  T&& value() && { return std::get<0>(std::move(state_)); }
  const ServiceError& error() const& { return std::get<1>(state_); }

 private:
  std::variant<T, ServiceError> state_;
};

template <>
class Result<void> {
 public:
  Result() = default;
  Result(ServiceError error) : error_(std::move(error)) {}  // NOLINT
  bool ok() const noexcept { return !error_.has_value(); }
  explicit operator bool() const noexcept { return ok(); }
  const ServiceError& error() const& { return *error_; }

 private:
  std::optional<ServiceError> error_;
};

/// An encoded mesh. Shared and immutable, so the daemon can cache one
/// encoding per (revision, format) and the server streams it without a copy.
struct EncodedMesh {
  std::uint64_t revision = 0;
  std::shared_ptr<const std::string> bytes;
};

class ScanService {
 public:
  virtual ~ScanService() = default;

  virtual StatusSnapshot status() const = 0;
  /// The current mesh revision, cheap (no encoding): answers If-None-Match.
  virtual std::uint64_t mesh_revision() const = 0;
  /// The current skin encoded in `format` (binary for ply and stl).
  virtual Result<EncodedMesh> mesh(MeshFormat format) const = 0;
  /// A JSON array, one object per level: z, contours, forest, transition.
  virtual Result<nlohmann::json> levels() const = 0;
  /// One level by index (0 = lowest); not_found when out of range.
  virtual Result<nlohmann::json> level(std::size_t index) const = 0;
  /// The scan report: per-slab transitions, ambiguous slabs, refinements, topology.
  virtual Result<nlohmann::json> report() const = 0;

  /// Starts a scan with the configured plan, its fields replaced by those
  /// `plan` gives (for this scan only). A bad field is invalid_argument
  /// naming it. Returns the new scan id; conflict when a scan runs.
  virtual Result<std::string> start_scan(const std::optional<PlanRequest>& plan) = 0;
  virtual Result<void> pause() = 0;
  virtual Result<void> resume() = 0;
  virtual Result<void> abort() = 0;
  virtual Result<void> home() = 0;
  virtual Result<void> stop_machine() = 0;
};

}  // namespace lamina::protocol
