#pragma once
// A ScanService for the HTTP fuzz targets: answers everything and counts the
// actions (POSTs that would move the machine) it was asked for.

#include <atomic>
#include <memory>
#include <optional>
#include <string>

#include "protocol/scan_service.hpp"

namespace lamina::fuzz {

using namespace lamina::protocol;

/// A service that answers everything and counts the actions it was asked for.
class CountingService : public ScanService {
 public:
  std::atomic<int> actions{0};
  StatusSnapshot status() const override { return {}; }
  std::uint64_t mesh_revision() const override { return 3; }
  Result<EncodedMesh> mesh(MeshFormat) const override {
    return EncodedMesh{3, std::make_shared<const std::string>("ply\n")};
  }
  Result<nlohmann::json> levels() const override { return nlohmann::json::array({{{"z", 1.0}}}); }
  Result<nlohmann::json> level(std::size_t index) const override {
    if (index > 0) return ServiceError{ServiceErrorKind::not_found, "no such level"};
    return nlohmann::json{{"z", 1.0}};
  }
  Result<nlohmann::json> report() const override { return nlohmann::json::object(); }
  Result<std::string> start_scan(const std::optional<PlanRequest>&) override { return (++actions, std::string("s")); }
  Result<void> pause() override { return (++actions, Result<void>{}); }
  Result<void> resume() override { return (++actions, Result<void>{}); }
  Result<void> abort() override { return (++actions, Result<void>{}); }
  Result<void> home() override { return (++actions, Result<void>{}); }
  Result<void> stop_machine() override { return (++actions, Result<void>{}); }
};

}  // namespace lamina::fuzz
