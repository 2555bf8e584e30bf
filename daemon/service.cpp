#include "daemon/service.hpp"

#include <utility>

namespace lamina::daemon {

DaemonService::DaemonService(std::shared_ptr<const ScanRecord> record, std::shared_ptr<ScanControl> control)
    : record_(std::move(record)), control_(std::move(control)) {}

void DaemonService::restore(std::shared_ptr<const FinishedScan> scan) {
  std::lock_guard lock(mutex_);
  restored_ = std::move(scan);
}

std::shared_ptr<const FinishedScan> DaemonService::restored() const {
  std::shared_ptr<const FinishedScan> scan;
  {
    std::lock_guard lock(mutex_);
    scan = restored_;
  }
  if (!scan || !record_->status().scan_id.empty()) return nullptr;  // a scan of this process has begun
  return scan;
}

protocol::StatusSnapshot DaemonService::status() const {
  auto live = record_->status();
  if (auto scan = restored(); scan && live.scan_id.empty()) return scan->status(std::move(live));
  return live;
}
std::uint64_t DaemonService::mesh_revision() const {
  if (auto scan = restored()) return scan->mesh_revision();
  return record_->mesh_revision();
}
protocol::Result<protocol::EncodedMesh> DaemonService::mesh(protocol::MeshFormat format) const {
  if (auto scan = restored()) return scan->mesh(format);
  return record_->encoded_mesh(format);
}
protocol::Result<nlohmann::json> DaemonService::levels() const { return record_->levels(); }
protocol::Result<nlohmann::json> DaemonService::level(std::size_t index) const { return record_->level(index); }
protocol::Result<nlohmann::json> DaemonService::report() const {
  if (auto scan = restored()) return scan->report();
  return record_->report();
}
protocol::Result<std::string> DaemonService::start_scan(const std::optional<protocol::PlanRequest>& plan) {
  return control_->start(plan);
}
protocol::Result<void> DaemonService::pause() { return control_->pause(); }
protocol::Result<void> DaemonService::resume() { return control_->resume(); }
protocol::Result<void> DaemonService::abort() { return control_->abort(); }
protocol::Result<void> DaemonService::home() { return control_->home(); }
protocol::Result<void> DaemonService::stop_machine() { return control_->stop_machine(); }

}  // namespace lamina::daemon
