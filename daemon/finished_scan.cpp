#include "daemon/finished_scan.hpp"

#include <algorithm>
#include <fstream>
#include <iterator>
#include <variant>
#include <vector>

#include <spdlog/logger.h>

#include "daemon/journal.hpp"
#include "reconstruct/mesh_io.hpp"

namespace lamina::daemon {

namespace {

constexpr const char* k_journal = "journal.lj";

std::optional<std::string> read_file(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return std::nullopt;
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

reconstruct::MeshFormat to_reconstruct(protocol::MeshFormat format) {
  switch (format) {
    case protocol::MeshFormat::ply: return reconstruct::MeshFormat::ply;
    case protocol::MeshFormat::stl: return reconstruct::MeshFormat::stl;
    case protocol::MeshFormat::obj: return reconstruct::MeshFormat::obj;
    case protocol::MeshFormat::off: return reconstruct::MeshFormat::off;
  }
  return reconstruct::MeshFormat::ply;
}

}  // namespace

std::optional<FinishedScan> FinishedScan::load_newest(const std::filesystem::path& state_dir,
                                                      const std::shared_ptr<spdlog::logger>& log) {
  std::error_code ec;
  std::vector<std::filesystem::path> folders;
  for (const auto& entry : std::filesystem::directory_iterator(state_dir, ec))
    if (entry.is_directory() && std::filesystem::exists(entry.path() / k_journal)) folders.push_back(entry.path());
  if (folders.empty()) return std::nullopt;
  const auto dir = *std::max_element(folders.begin(), folders.end());  // the order resume_from_journal uses

  auto journal = read_journal(dir / k_journal);
  if (!journal || journal->records.empty()) return std::nullopt;
  const auto* end = std::get_if<journal::ScanEnd>(&journal->records.back());
  if (!end || end->outcome == journal::ScanEnd::Outcome::fault) return std::nullopt;
  const auto text = read_file(dir / "report.json");
  if (!text) {
    if (log) log->warn("scan {} has ended but has no report.json: not served after this restart", dir.filename().string());
    return std::nullopt;
  }
  FinishedScan scan;
  scan.report_ = nlohmann::json::parse(*text, nullptr, false);
  if (scan.report_.is_discarded() || !scan.report_.is_object()) {
    if (log) log->warn("{}: not valid JSON: the scan is not served after this restart", (dir / "report.json").string());
    return std::nullopt;
  }
  scan.scan_id_ = dir.filename().string();
  scan.dir_ = dir;
  scan.state_ = end->outcome == journal::ScanEnd::Outcome::done ? protocol::ScanState::done : protocol::ScanState::aborted;
  // A new revision: OBJ and OFF are re-encoded from mesh.ply's floats, so
  // their text is not what the scan served under its last revision's ETag.
  scan.mesh_revision_ = scan.report_.value("mesh_revision", std::uint64_t{0}) + 1;
  if (log)
    log->info("serving the last scan, {} ({}), from {}", scan.scan_id_, protocol::to_string(scan.state_), dir.string());
  return scan;
}

protocol::StatusSnapshot FinishedScan::status(protocol::StatusSnapshot live) const {
  live.state = state_;
  live.scan_id = scan_id_;
  const auto count = [&](const char* key) {
    const auto it = report_.find(key);
    return it != report_.end() && it->is_array() ? static_cast<int>(it->size()) : 0;
  };
  live.levels_done = count("levels");
  live.levels_planned = live.levels_done + count("refused_levels");
  live.hits = report_.value("hits", std::uint64_t{0});
  live.current_level_z_mm.reset();
  live.mesh_revision = mesh_revision_;
  live.fault_reason.clear();
  live.machine_time_s = 0;
  if (const auto probing = report_.find("probing"); probing != report_.end() && probing->is_object()) {
    if (const auto elapsed = probing->find("elapsed_s"); elapsed != probing->end() && elapsed->is_number())
      live.machine_time_s = elapsed->get<double>();
    live.extra["probing"] = *probing;  // status `probing`, as the scan's own process served it
  }
  live.remaining_machine_time_s = 0.0;
  return live;
}

protocol::Result<protocol::EncodedMesh> FinishedScan::mesh(protocol::MeshFormat format) const {
  std::lock_guard lock(encodings_->mutex);
  if (auto cached = encodings_->by_format.find(format); cached != encodings_->by_format.end()) return cached->second;
  const auto file = dir_ / "mesh.ply";
  if (!std::filesystem::exists(file))
    return protocol::ServiceError{protocol::ServiceErrorKind::not_found, "the last scan (" + scan_id_ + ") has no mesh"};
  protocol::EncodedMesh encoded{mesh_revision_, nullptr};
  try {
    if (format == protocol::MeshFormat::ply) {
      auto bytes = read_file(file);
      if (!bytes) throw std::runtime_error("cannot read " + file.string());
      encoded.bytes = std::make_shared<const std::string>(std::move(*bytes));
    } else {
      encoded.bytes = std::make_shared<const std::string>(
          reconstruct::encode_mesh(reconstruct::read_mesh_file(file), to_reconstruct(format)));
    }
  } catch (const std::exception& e) {
    return protocol::ServiceError{protocol::ServiceErrorKind::internal,
                                  "the last scan's mesh cannot be served: " + std::string(e.what())};
  }
  encodings_->by_format[format] = encoded;
  return encoded;
}

}  // namespace lamina::daemon
