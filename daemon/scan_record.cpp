#include "daemon/scan_record.hpp"

#include <fstream>
#include <utility>

#include "reconstruct/level.hpp"
#include "reconstruct/mesh_check.hpp"
#include "reconstruct/mesh_io.hpp"
#include "reconstruct/report_json.hpp"

namespace lamina::daemon {

using nlohmann::json;
using protocol::EventType;

namespace {

reconstruct::MeshFormat to_reconstruct(protocol::MeshFormat format) {
  switch (format) {
    case protocol::MeshFormat::ply: return reconstruct::MeshFormat::ply;
    case protocol::MeshFormat::stl: return reconstruct::MeshFormat::stl;
    case protocol::MeshFormat::obj: return reconstruct::MeshFormat::obj;
    case protocol::MeshFormat::off: return reconstruct::MeshFormat::off;
  }
  return reconstruct::MeshFormat::ply;
}

/// The cleaned, oriented contours of a level with the forest, as the API
/// shows them. Falls back to the raw polygons if the level does not prepare
/// (it was accepted by the skin, so this is not expected).
json contours_json(const reconstruct::RawLevel& raw) {
  json contours = json::array();
  auto prepared = reconstruct::prepare_level(raw);
  if (!prepared) {
    for (const auto& c : raw.contours) {
      json points = json::array();
      for (const auto& p : c.points) points.push_back({p.x, p.y});
      contours.push_back({{"points", points}});
    }
    return contours;
  }
  const auto& level = prepared.value();
  for (std::size_t i = 0; i < level.contours.size(); ++i) {
    json points = json::array();
    for (const auto& p : level.contours[i].points) points.push_back({p.x, p.y});
    const auto& node = level.forest.nodes[i];
    contours.push_back({{"points", points},
                        {"depth", node.depth},
                        {"parent", node.parent},
                        {"wall", node.kind == reconstruct::WallKind::kHole ? "hole" : "outer"},
                        {"area_mm2", node.area}});
  }
  return contours;
}

}  // namespace

ScanRecord::ScanRecord(std::shared_ptr<protocol::EventHub> hub) : hub_(std::move(hub)) {}

void ScanRecord::begin_scan(const std::string& scan_id, int levels_planned) {
  std::lock_guard lock(mutex_);
  const auto revision = status_.mesh_revision;
  status_ = {};
  status_.scan_id = scan_id;
  status_.levels_planned = levels_planned;
  status_.mesh_revision = revision;
  levels_.clear();
  skin_report_ = {};
  refinements_ = json::array();
  mesh_.reset();
  check_.reset();
  encoded_.clear();
  machine_time_s_ = 0;
  probe_moves_ = touches_ = 0;
  remaining_machine_time_s_.reset();
}

void ScanRecord::set_state(protocol::ScanState state, const std::string& reason) {
  json event;
  {
    std::lock_guard lock(mutex_);
    status_.state = state;
    status_.fault_reason = state == protocol::ScanState::fault ? reason : std::string();
    if (state == protocol::ScanState::done || state == protocol::ScanState::aborted) status_.current_level_z_mm.reset();
    event = {{"state", protocol::to_string(state)}, {"scan_id", status_.scan_id},
             {"levels_planned", status_.levels_planned}};
    if (!reason.empty()) event["reason"] = reason;
  }
  hub_->publish(EventType::state, std::move(event));
  if (state == protocol::ScanState::fault) hub_->publish(EventType::fault, {{"reason", reason}});
}

void ScanRecord::set_levels_planned(int levels_planned) {
  std::lock_guard lock(mutex_);
  status_.levels_planned = levels_planned;
}

void ScanRecord::level_started(double z) {
  int planned = 0;
  std::size_t index = 0;
  {
    std::lock_guard lock(mutex_);
    status_.current_level_z_mm = z;
    planned = status_.levels_planned;
    index = levels_.size();
  }
  hub_->publish(EventType::level_started, {{"level", index}, {"z", z}, {"levels_planned", planned}});
}

void ScanRecord::set_hits(std::uint64_t count) {
  std::lock_guard lock(mutex_);
  status_.hits = count;
}

void ScanRecord::snapshot_skin_locked(const reconstruct::Skin& skin) {
  mesh_ = std::make_shared<const reconstruct::TriangleMesh>(skin.mesh());
  skin_report_ = skin.report();
  check_.reset();
  ++status_.mesh_revision;
  encoded_.clear();
}

void ScanRecord::level_done(const reconstruct::RawLevel& level, const reconstruct::Skin& skin, bool refined) {
  json contours = contours_json(level);  // outside the lock: prepares the level
  json done, slab_events = json::array(), mesh_event;
  {
    std::lock_guard lock(mutex_);
    levels_[level.z] = LevelEntry{level.z, refined, contours};
    status_.levels_done = static_cast<int>(levels_.size());
    snapshot_skin_locked(skin);
    std::size_t index = static_cast<std::size_t>(std::distance(levels_.begin(), levels_.find(level.z)));
    done = {{"level", index}, {"z", level.z}, {"contours", level.contours.size()}, {"hits", status_.hits},
            {"refined", refined}};
    // The slabs touching the new level: below and above it.
    for (std::size_t i = 0; i < skin_report_.slabs.size(); ++i) {
      const auto& slab = skin_report_.slabs[i];
      if (slab.lower_z != level.z && slab.upper_z != level.z) continue;
      json kinds = json::array();
      for (const auto& t : slab.transitions) kinds.push_back(reconstruct::to_string(t.kind));
      slab_events.push_back(
          {{"lower", i}, {"upper", i + 1}, {"lower_z", slab.lower_z}, {"upper_z", slab.upper_z},
           {"transition", kinds}, {"ambiguous", slab.ambiguous}});
    }
    mesh_event = {{"revision", status_.mesh_revision}, {"triangles", mesh_->triangles.size()}};
  }
  hub_->publish(EventType::level_done, std::move(done));
  for (auto& e : slab_events) hub_->publish(EventType::slab, std::move(e));
  hub_->publish(EventType::mesh, std::move(mesh_event));
}

void ScanRecord::skin_finished(const reconstruct::Skin& skin) {
  json mesh_event;
  {
    std::lock_guard lock(mutex_);
    snapshot_skin_locked(skin);
  }
  // The full check (self-intersections) runs once, on the session thread.
  auto check = reconstruct::check_mesh(*mesh());
  {
    std::lock_guard lock(mutex_);
    check_ = check;
    mesh_event = {{"revision", status_.mesh_revision}, {"triangles", mesh_->triangles.size()}, {"closed", check.closed}};
  }
  hub_->publish(EventType::mesh, std::move(mesh_event));
}

void ScanRecord::refine(double lower_z, double upper_z, double z, const std::string& reason) {
  json event{{"lower_z", lower_z}, {"upper_z", upper_z}, {"z", z}, {"reason", reason}};
  {
    std::lock_guard lock(mutex_);
    refinements_.push_back(event);
    ++status_.levels_planned;
  }
  hub_->publish(EventType::refine, std::move(event));
}

void ScanRecord::warning(const std::string& message) {
  {
    std::lock_guard lock(mutex_);
    status_.warnings.push_back(message);
    if (status_.warnings.size() > 100) status_.warnings.erase(status_.warnings.begin());
  }
  hub_->publish(EventType::warning, {{"message", message}});
}

void ScanRecord::set_device(const std::string& device_state, std::optional<std::array<double, 3>> position) {
  std::lock_guard lock(mutex_);
  status_.device_state = device_state;
  if (position) device_position_ = position;
}

void ScanRecord::set_machine_time(double elapsed_s, std::optional<double> remaining_s) {
  std::lock_guard lock(mutex_);
  machine_time_s_ = elapsed_s;
  remaining_machine_time_s_ = remaining_s;
}

void ScanRecord::count_probe(bool touched) {
  std::lock_guard lock(mutex_);
  ++probe_moves_;
  touches_ += touched;
}

protocol::StatusSnapshot ScanRecord::status() const {
  std::lock_guard lock(mutex_);
  protocol::StatusSnapshot status = status_;
  status.extra["machine_time_s"] = machine_time_s_;
  if (remaining_machine_time_s_) status.extra["remaining_machine_time_s"] = *remaining_machine_time_s_;
  if (device_position_) status.extra["device_position"] = *device_position_;
  return status;
}

std::uint64_t ScanRecord::mesh_revision() const {
  std::lock_guard lock(mutex_);
  return status_.mesh_revision;
}

std::shared_ptr<const reconstruct::TriangleMesh> ScanRecord::mesh() const {
  std::lock_guard lock(mutex_);
  return mesh_;
}

protocol::Result<protocol::EncodedMesh> ScanRecord::encoded_mesh(protocol::MeshFormat format) const {
  std::shared_ptr<const reconstruct::TriangleMesh> mesh;
  std::uint64_t revision = 0;
  {
    std::lock_guard lock(mutex_);
    if (!mesh_) return protocol::ServiceError{protocol::ServiceErrorKind::not_found, "no mesh yet: no level has been scanned"};
    if (auto cached = encoded_.find(format); cached != encoded_.end()) return cached->second;
    mesh = mesh_;
    revision = status_.mesh_revision;
  }
  // Encode outside the lock: readers of status are never held up by a big mesh.
  protocol::EncodedMesh encoded{revision,
                                std::make_shared<const std::string>(reconstruct::encode_mesh(*mesh, to_reconstruct(format)))};
  std::lock_guard lock(mutex_);
  if (status_.mesh_revision == revision) encoded_[format] = encoded;
  return encoded;
}

json ScanRecord::level_json_locked(std::size_t index) const {
  auto it = levels_.begin();
  std::advance(it, static_cast<std::ptrdiff_t>(index));
  const LevelEntry& entry = it->second;
  json j{{"index", index}, {"z", entry.z}, {"refined", entry.refined}, {"contours", entry.contours}};
  for (const auto& slab : skin_report_.slabs) {
    if (slab.lower_z != entry.z) continue;
    json kinds = json::array();
    for (const auto& t : slab.transitions) kinds.push_back(reconstruct::to_string(t.kind));
    j["transition_above"] = {{"kinds", kinds}, {"ambiguous", slab.ambiguous}, {"upper_z", slab.upper_z}};
  }
  if (!j.contains("transition_above")) j["transition_above"] = nullptr;
  return j;
}

json ScanRecord::levels() const {
  std::lock_guard lock(mutex_);
  json all = json::array();
  for (std::size_t i = 0; i < levels_.size(); ++i) all.push_back(level_json_locked(i));
  return all;
}

protocol::Result<json> ScanRecord::level(std::size_t index) const {
  std::lock_guard lock(mutex_);
  if (index >= levels_.size())
    return protocol::ServiceError{protocol::ServiceErrorKind::not_found,
                                  "no level " + std::to_string(index) + ": " + std::to_string(levels_.size()) +
                                      " levels scanned so far"};
  return level_json_locked(index);
}

json ScanRecord::report() const {
  std::optional<reconstruct::MeshCheck> check;
  reconstruct::SkinReport report;
  json refinements;
  protocol::StatusSnapshot status;
  json probing;
  {
    std::lock_guard lock(mutex_);
    // Counted by this daemon process: after a resume, since the resume.
    // elapsed_s is wall time: the machine's on real hardware; a time-scaled
    // simulator ran `time_scale` times more.
    probing = {{"probe_moves", probe_moves_}, {"touches", touches_}, {"elapsed_s", machine_time_s_}};
    check = check_;
    report = skin_report_;
    refinements = refinements_;
    status = status_;
  }
  json j = reconstruct::skin_report_json(report, check ? &*check : nullptr);
  j["scan_id"] = status.scan_id;
  j["state"] = protocol::to_string(status.state);
  j["hits"] = status.hits;
  j["refinements"] = refinements;
  j["mesh_revision"] = status.mesh_revision;
  j["probing"] = probing;
  return j;
}

std::optional<std::string> write_results(const ScanRecord& record, const std::filesystem::path& dir) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) return "cannot create " + dir.string() + ": " + ec.message();
  // The temporary names keep their extension: it picks the mesh format.
  const auto mesh_tmp = dir / "mesh.tmp.ply", report_tmp = dir / "report.tmp.json";
  try {
    if (auto mesh = record.mesh()) {
      reconstruct::write_mesh_file(*mesh, mesh_tmp);
      std::filesystem::rename(mesh_tmp, dir / "mesh.ply");
    }
    {
      std::ofstream report(report_tmp);
      report << record.report().dump(2) << '\n';
      report.flush();
      if (!report) throw std::runtime_error("cannot write " + report_tmp.string());
    }
    std::filesystem::rename(report_tmp, dir / "report.json");
  } catch (const std::exception& e) {
    std::filesystem::remove(mesh_tmp, ec);
    std::filesystem::remove(report_tmp, ec);
    return std::string(e.what());
  }
  return std::nullopt;
}

}  // namespace lamina::daemon
