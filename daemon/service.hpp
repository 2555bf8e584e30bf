#pragma once
// DaemonService: the daemon's side of protocol::ScanService. Reads come from
// the ScanRecord (snapshots under its lock); commands go to the ScanControl
// (the scan session), which begins the action and returns at once.

#include <memory>
#include <mutex>
#include <optional>
#include <string>

#include <nlohmann/json.hpp>

#include "daemon/finished_scan.hpp"
#include "daemon/scan_record.hpp"
#include "protocol/scan_service.hpp"

namespace lamina::daemon {

/// What the API may ask of the running scan; implemented by the scan session.
class ScanControl {
public:
  virtual ~ScanControl() = default;
  virtual protocol::Result<std::string> start(const std::optional<protocol::PlanRequest>& plan) = 0;
  virtual protocol::Result<void> pause() = 0;
  virtual protocol::Result<void> resume() = 0;
  virtual protocol::Result<void> abort() = 0;
  virtual protocol::Result<void> home() = 0;
  virtual protocol::Result<void> stop_machine() = 0;
};

class DaemonService final : public protocol::ScanService {
public:
  DaemonService(std::shared_ptr<const ScanRecord> record, std::shared_ptr<ScanControl> control);

  /// After a restart: serve `scan` (the last one that ended, from its
  /// folder) until the record holds a scan of this process.
  void restore(std::shared_ptr<const FinishedScan> scan);

  protocol::StatusSnapshot status() const override;
  std::uint64_t mesh_revision() const override;
  protocol::Result<protocol::EncodedMesh> mesh(protocol::MeshFormat format) const override;
  protocol::Result<nlohmann::json> levels() const override;
  protocol::Result<nlohmann::json> level(std::size_t index) const override;
  protocol::Result<nlohmann::json> report() const override;
  protocol::Result<std::string> start_scan(const std::optional<protocol::PlanRequest>& plan) override;
  protocol::Result<void> pause() override;
  protocol::Result<void> resume() override;
  protocol::Result<void> abort() override;
  protocol::Result<void> home() override;
  protocol::Result<void> stop_machine() override;

private:
  /// The restored scan while no scan of this process has begun.
  std::shared_ptr<const FinishedScan> restored() const;

  std::shared_ptr<const ScanRecord> record_;
  std::shared_ptr<ScanControl> control_;
  mutable std::mutex mutex_;
  std::shared_ptr<const FinishedScan> restored_;
};

}  // namespace lamina::daemon
