#pragma once
// FinishedScan: the last scan that ended before this process started, as its
// folder in state_dir keeps it (mesh.ply, report.json, a journal that ends
// with ScanEnd). After a restart the API serves it (status, mesh, report)
// until a new scan begins, so that a finished scan is not lost to clients
// because the daemon was restarted.

#include <cstdint>
#include <filesystem>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>

#include <nlohmann/json.hpp>

#include "protocol/scan_service.hpp"

namespace spdlog {
class logger;
}

namespace lamina::daemon {

class FinishedScan {
public:
  /// The newest scan folder of `state_dir`, when its journal ends with a
  /// ScanEnd (done or aborted) and its report.json is there; nullopt
  /// otherwise (an unfinished newest scan is the resume's business).
  static std::optional<FinishedScan> load_newest(const std::filesystem::path& state_dir,
                                                 const std::shared_ptr<spdlog::logger>& log);

  const std::string& scan_id() const { return scan_id_; }
  protocol::ScanState state() const { return state_; }
  /// The scan's last revision + 1: its mesh as served from mesh.ply.
  std::uint64_t mesh_revision() const { return mesh_revision_; }
  const nlohmann::json& report() const { return report_; }
  /// The scan's fields of GET /status laid over `live` (the device's state and
  /// the daemon's warnings stay those of now).
  protocol::StatusSnapshot status(protocol::StatusSnapshot live) const;
  /// mesh.ply as written; other formats encoded from it once each.
  protocol::Result<protocol::EncodedMesh> mesh(protocol::MeshFormat format) const;

  FinishedScan(FinishedScan&&) = default;

private:
  FinishedScan() = default;
  std::string scan_id_;
  std::filesystem::path dir_;
  protocol::ScanState state_ = protocol::ScanState::done;
  std::uint64_t mesh_revision_ = 0;
  nlohmann::json report_;
  struct Encodings {
    std::mutex mutex;
    std::map<protocol::MeshFormat, protocol::EncodedMesh> by_format;
  };
  std::unique_ptr<Encodings> encodings_ = std::make_unique<Encodings>();
};

}  // namespace lamina::daemon
