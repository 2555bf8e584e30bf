#include "daemon/scan_record.hpp"

#include <algorithm>
#include <cstdio>
#include <fstream>
#include <utility>

#include "reconstruct/level.hpp"
#include "reconstruct/mesh_check.hpp"
#include "reconstruct/mesh_io.hpp"
#include "reconstruct/report_json.hpp"

namespace lamina::daemon {

using nlohmann::json;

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

/// The contours of a level as the API shows them: the skin's cleaned,
/// oriented polygons (shared with the mesh snapshot) with their forest.
/// Built when asked: a level's JSON is ~7 times its points' size.
std::vector<protocol::ContourPayload> contour_payloads(const reconstruct::LevelVertices& vertices,
                                                       const std::vector<ScanRecord::ContourNode>& nodes) {
  std::vector<protocol::ContourPayload> contours;
  contours.reserve(nodes.size());
  for (std::size_t i = 0; i < nodes.size(); ++i) {
    const std::size_t begin = vertices.base.at(i);
    const std::size_t end = i + 1 < vertices.base.size() ? vertices.base[i + 1] : vertices.points.size();
    protocol::ContourPayload contour;
    contour.points.reserve(end - begin);
    for (std::size_t k = begin; k < end; ++k) contour.points.push_back({vertices.points[k].x, vertices.points[k].y});
    contour.depth = nodes[i].depth;
    contour.parent = nodes[i].parent;
    contour.hole = nodes[i].hole;
    contour.area_mm2 = nodes[i].area;
    contours.push_back(std::move(contour));
  }
  return contours;
}

std::vector<std::string> transition_kinds(const reconstruct::SlabReport& slab) {
  std::vector<std::string> kinds;
  for (const auto& t : slab.transitions) kinds.emplace_back(reconstruct::to_string(t.kind));
  return kinds;
}

}  // namespace

ScanRecord::ScanRecord(std::shared_ptr<protocol::EventHub> hub) : hub_(std::move(hub)) {}

void ScanRecord::begin_scan(const std::string& scan_id, int levels_planned, const protocol::ScanPlan& plan) {
  std::lock_guard lock(mutex_);
  protocol::StatusSnapshot next;
  // The machine is the same one: what the device is and where its stylus
  // is stay (an empty device line was the status after a first scan).
  next.device_state = status_.device_state;
  next.device = status_.device;
  next.device_position = status_.device_position;
  next.mesh_revision = status_.mesh_revision;
  next.scan_id = scan_id;
  next.levels_planned = levels_planned;
  next.plan = plan;
  status_ = std::move(next);
  levels_.clear();
  level_reports_.clear();
  slab_reports_.clear();
  skin_finished_ = false;
  implied_euler_ = 0;
  refinements_ = json::array();
  refused_levels_ = json::array();
  mesh_.reset();
  check_.reset();
  encoded_.clear();
  status_.machine_time_s = 0;
  status_.remaining_machine_time_s.reset();
  probing_ = json::object();
  refusals_ = json::array();
  searches_.clear();
  survey_ = nullptr;
}

void ScanRecord::continue_revisions(std::uint64_t revision) {
  std::lock_guard lock(mutex_);
  status_.mesh_revision = std::max(status_.mesh_revision, revision);
}

void ScanRecord::set_state(protocol::ScanState state, const std::string& reason) {
  protocol::StateEvent event;
  {
    std::lock_guard lock(mutex_);
    status_.state = state;
    status_.fault_reason = state == protocol::ScanState::fault ? reason : std::string();
    if (state == protocol::ScanState::done || state == protocol::ScanState::aborted) status_.current_level_z_mm.reset();
    event = {state, status_.scan_id, status_.levels_planned, reason};
  }
  hub_->publish(event);
  if (state == protocol::ScanState::fault) hub_->publish(protocol::FaultEvent{reason});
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
    // The index it will have: a refined level goes in below levels done.
    index = static_cast<std::size_t>(std::distance(levels_.begin(), levels_.lower_bound(z)));
  }
  hub_->publish(protocol::LevelStartedEvent{index, z, planned});
}

void ScanRecord::set_hits(std::uint64_t count) {
  std::lock_guard lock(mutex_);
  status_.hits = count;
}

void ScanRecord::install_locked(SkinSnapshot snapshot) {
  mesh_ = std::move(snapshot.mesh);
  if (snapshot.full) {
    level_reports_.clear();
    slab_reports_.clear();
    for (auto& level : snapshot.full->levels) level_reports_.emplace(level.z, std::move(level));
    for (auto& slab : snapshot.full->slabs) slab_reports_.emplace(slab.lower_z, std::move(slab));
  }
  if (snapshot.level) level_reports_.insert_or_assign(snapshot.level->z, std::move(*snapshot.level));
  for (auto& [lower_z, slab] : snapshot.slabs) {
    if (slab) slab_reports_.insert_or_assign(lower_z, std::move(*slab));
    else slab_reports_.erase(lower_z);
  }
  skin_finished_ = snapshot.finished;
  implied_euler_ = snapshot.implied_euler_characteristic;
  check_.reset();
  ++status_.mesh_revision;
  // encoded_ keeps the old revision's bytes: the next GET drops them on its
  // io thread, so the scan thread never frees a mesh-sized buffer per level.
}

ScanRecord::SkinSnapshot ScanRecord::level_snapshot(const reconstruct::Skin& skin, double z) {
  SkinSnapshot s;
  s.mesh = std::make_shared<const reconstruct::SkinMeshSnapshot>(skin.mesh_snapshot());
  if (const auto* level = skin.level_report(z)) s.level = *level;
  // A level changes the slab that starts below it (new, or the one it
  // split) and the one that starts at it.
  const auto z_all = skin.level_z();
  const auto at = std::lower_bound(z_all.begin(), z_all.end(), z);
  std::vector<double> lowers{z};
  if (at != z_all.begin()) lowers.push_back(*std::prev(at));
  for (double lower : lowers) {
    const auto* slab = skin.slab_report(lower);
    s.slabs.emplace_back(lower, slab ? std::optional<reconstruct::SlabReport>(*slab) : std::nullopt);
  }
  s.finished = skin.finished();
  s.implied_euler_characteristic = skin.implied_euler_characteristic();
  return s;
}

ScanRecord::SkinSnapshot ScanRecord::full_snapshot(const reconstruct::Skin& skin) {
  SkinSnapshot s;
  s.mesh = std::make_shared<const reconstruct::SkinMeshSnapshot>(skin.mesh_snapshot());
  s.full = skin.report();
  s.finished = s.full->finished;
  s.implied_euler_characteristic = s.full->implied_euler_characteristic;
  return s;
}

reconstruct::SkinReport ScanRecord::skin_report_locked() const {
  reconstruct::SkinReport report;
  report.finished = skin_finished_;
  report.implied_euler_characteristic = implied_euler_;
  report.levels.reserve(level_reports_.size());
  for (const auto& [z, level] : level_reports_) report.levels.push_back(level);
  report.slabs.reserve(slab_reports_.size());
  for (const auto& [z, slab] : slab_reports_) {
    report.slabs.push_back(slab);
    if (slab.ambiguous) ++report.ambiguous_slabs;
  }
  return report;
}

void ScanRecord::level_done(const reconstruct::RawLevel& level, const reconstruct::Skin& skin, bool refined,
                            std::uint64_t hits) {
  auto snapshot = level_snapshot(skin, level.z);  // outside the lock
  LevelEntry entry{level.z, refined, hits, nullptr, {}};
  for (const auto& piece : snapshot.mesh->levels)  // the skin's own cleaned contours
    if (piece->z == level.z) entry.vertices = piece;
  if (const auto* prepared = skin.level(level.z)) {
    for (const auto& node : prepared->forest.nodes)
      entry.contours.push_back({node.depth, node.parent, node.kind == reconstruct::WallKind::kHole, node.area});
  }
  protocol::LevelDoneEvent done;
  std::vector<protocol::SlabEvent> slab_events;
  protocol::MeshEvent mesh_event;
  {
    std::lock_guard lock(mutex_);
    levels_[level.z] = std::move(entry);
    status_.levels_done = static_cast<int>(levels_.size());
    install_locked(std::move(snapshot));
    std::size_t index = static_cast<std::size_t>(std::distance(levels_.begin(), levels_.find(level.z)));
    done = {index,        level.z, level.contours.size(), hits, status_.hits, refined, status_.machine_time_s,
            status_.remaining_machine_time_s};
    // The slabs touching the new level: below and above it.
    std::size_t i = 0;
    for (auto it = slab_reports_.begin(); it != slab_reports_.end(); ++it, ++i) {
      const auto& slab = it->second;
      if (slab.lower_z != level.z && slab.upper_z != level.z) continue;
      slab_events.push_back({i, i + 1, slab.lower_z, slab.upper_z, transition_kinds(slab), slab.ambiguous});
    }
    mesh_event = {status_.mesh_revision, mesh_->triangle_count(), std::nullopt};
  }
  hub_->publish(done);
  for (const auto& e : slab_events) hub_->publish(e);
  hub_->publish(mesh_event);
}

void ScanRecord::skin_finished(const reconstruct::Skin& skin) {
  protocol::MeshEvent mesh_event;
  auto snapshot = full_snapshot(skin);  // the caps are triangulated here, outside the lock
  {
    std::lock_guard lock(mutex_);
    install_locked(std::move(snapshot));
  }
  // The full check (self-intersections) runs once, on the session thread.
  auto check = reconstruct::check_mesh(*mesh());
  {
    std::lock_guard lock(mutex_);
    check_ = check;
    mesh_event = {status_.mesh_revision, mesh_->triangle_count(), check.closed};
  }
  hub_->publish(mesh_event);
}

void ScanRecord::refine(double lower_z, double upper_z, double z, const std::string& reason) {
  const protocol::RefineEvent event{lower_z, upper_z, z, reason};
  {
    std::lock_guard lock(mutex_);
    refinements_.push_back(json(protocol::EventPayload(event)));
    refinements_.back().erase("type");
    ++status_.levels_planned;
  }
  hub_->publish(event);
}

void ScanRecord::warning(const std::string& message) {
  {
    std::lock_guard lock(mutex_);
    status_.warnings.push_back(message);
    if (status_.warnings.size() > 100) status_.warnings.erase(status_.warnings.begin());
  }
  hub_->publish(protocol::WarningEvent{message});
}

void ScanRecord::level_refused(double z, const std::string& reason) {
  {
    std::lock_guard lock(mutex_);
    refused_levels_.push_back({{"z", z}, {"reason", reason}});
  }
  char text[64];
  std::snprintf(text, sizeof text, "level z=%.4f: ", z);
  warning(text + reason);
}

void ScanRecord::set_device(const std::string& device_state) {
  std::lock_guard lock(mutex_);
  status_.device_state = device_state;
}

void ScanRecord::set_device_summary(const protocol::DeviceSummary& device) {
  std::lock_guard lock(mutex_);
  status_.device = device;
}

void ScanRecord::set_stylus(const std::array<double, 3>& position) {
  std::lock_guard lock(mutex_);
  status_.device_position = position;
}

void ScanRecord::set_probing(json probing, double elapsed_s, std::optional<double> remaining_s) {
  std::lock_guard lock(mutex_);
  probing_ = std::move(probing);
  status_.machine_time_s = elapsed_s;
  status_.remaining_machine_time_s = remaining_s;
}

namespace {
constexpr std::size_t k_refusals_kept = 20;
}

void ScanRecord::refusal(double z, const std::string& message) {
  {
    std::lock_guard lock(mutex_);
    if (refusals_.size() < k_refusals_kept) refusals_.push_back({{"z", z}, {"message", message}});
  }
  char text[64];
  std::snprintf(text, sizeof text, "level z=%.4f: the machine refused a move: ", z);
  warning(text + message);
}

void ScanRecord::level_search(double z, json search) {
  std::lock_guard lock(mutex_);
  searches_[z] = std::move(search);
}

void ScanRecord::annotate_level(double z, const json& fields) {
  std::lock_guard lock(mutex_);
  auto& entry = searches_[z];
  if (!entry.is_object()) entry = json::object();
  for (const auto& [key, value] : fields.items()) entry[key] = value;
}

void ScanRecord::set_survey(json survey) {
  std::lock_guard lock(mutex_);
  survey_ = std::move(survey);
}

protocol::StatusSnapshot ScanRecord::status() const {
  std::lock_guard lock(mutex_);
  protocol::StatusSnapshot status = status_;
  if (!probing_.empty()) status.extra["probing"] = probing_;
  return status;
}

std::uint64_t ScanRecord::mesh_revision() const {
  std::lock_guard lock(mutex_);
  return status_.mesh_revision;
}

std::shared_ptr<const reconstruct::TriangleMesh> ScanRecord::mesh() const {
  std::shared_ptr<const reconstruct::SkinMeshSnapshot> snapshot;
  {
    std::lock_guard lock(mutex_);
    snapshot = mesh_;
  }
  if (!snapshot) return nullptr;
  return std::make_shared<const reconstruct::TriangleMesh>(reconstruct::assemble_mesh(*snapshot));  // outside the lock
}

protocol::Result<protocol::EncodedMesh> ScanRecord::encoded_mesh(protocol::MeshFormat format) const {
  std::shared_ptr<const reconstruct::SkinMeshSnapshot> mesh;
  std::uint64_t revision = 0;
  std::map<protocol::MeshFormat, protocol::EncodedMesh> stale;
  {
    std::lock_guard lock(mutex_);
    if (!mesh_) return protocol::ServiceError{protocol::ServiceErrorKind::not_found, "no mesh yet: no level has been scanned"};
    if (auto cached = encoded_.find(format); cached != encoded_.end() && cached->second.revision == status_.mesh_revision)
      return cached->second;
    for (auto it = encoded_.begin(); it != encoded_.end();) {  // older revisions: freed below, outside the lock
      if (it->second.revision == status_.mesh_revision) {
        ++it;
      } else {
        stale.insert(encoded_.extract(it++));
      }
    }
    mesh = mesh_;
    revision = status_.mesh_revision;
  }
  stale.clear();
  // Assemble and encode outside the lock: readers of status are never held
  // up by a big mesh, nor the scan session publishing the next revision.
  protocol::EncodedMesh encoded{revision, std::make_shared<const std::string>(reconstruct::encode_mesh(
                                              reconstruct::assemble_mesh(*mesh), to_reconstruct(format)))};
  std::lock_guard lock(mutex_);
  if (status_.mesh_revision == revision) encoded_[format] = encoded;
  return encoded;
}

protocol::LevelPayload ScanRecord::level_payload_locked(std::size_t index) const {
  auto it = levels_.begin();
  std::advance(it, static_cast<std::ptrdiff_t>(index));
  const LevelEntry& entry = it->second;
  protocol::LevelPayload level;
  level.index = index;
  level.z = entry.z;
  level.refined = entry.refined;
  level.hits = entry.hits;
  if (entry.vertices) level.contours = contour_payloads(*entry.vertices, entry.contours);
  if (auto found = slab_reports_.find(entry.z); found != slab_reports_.end())
    level.transition_above = protocol::TransitionAbove{transition_kinds(found->second), found->second.ambiguous,
                                                       found->second.upper_z};
  return level;
}

json ScanRecord::levels() const {
  std::lock_guard lock(mutex_);
  json all = json::array();
  for (std::size_t i = 0; i < levels_.size(); ++i) all.push_back(level_payload_locked(i));
  return all;
}

protocol::Result<json> ScanRecord::level(std::size_t index) const {
  std::lock_guard lock(mutex_);
  if (index >= levels_.size())
    return protocol::ServiceError{protocol::ServiceErrorKind::not_found,
                                  "no level " + std::to_string(index) + ": " + std::to_string(levels_.size()) +
                                      " levels scanned so far"};
  return json(level_payload_locked(index));
}

json ScanRecord::report() const {
  std::optional<reconstruct::MeshCheck> check;
  reconstruct::SkinReport report;
  json refinements, refused;
  protocol::StatusSnapshot status;
  json probing, survey;
  std::map<double, json> searches;
  {
    std::lock_guard lock(mutex_);
    // Counted over every process of the scan (the journal carries them).
    // elapsed_s is the machine's own clock when it keeps one (the in-process
    // machine), else wall time (a real machine's; a time-scaled lamina-sim
    // ran `time_scale` times more).
    probing = probing_;
    if (!probing.contains("elapsed_s")) probing["elapsed_s"] = status_.machine_time_s;
    probing["refusals"] = refusals_;
    searches = searches_;
    survey = survey_;
    check = check_;
    report = skin_report_locked();
    refinements = refinements_;
    refused = refused_levels_;
    status = status_;
  }
  json j = reconstruct::skin_report_json(report, check ? &*check : nullptr);
  j["scan_id"] = status.scan_id;
  j["state"] = protocol::to_string(status.state);
  j["hits"] = status.hits;
  j["refinements"] = refinements;
  j["refused_levels"] = refused;
  j["mesh_revision"] = status.mesh_revision;
  j["probing"] = probing;
  // How each level was searched, beside its entry in `levels`.
  if (j.contains("levels") && j["levels"].is_array())
    for (auto& level : j["levels"])
      if (level.contains("z"))
        if (auto it = searches.find(level["z"].get<double>()); it != searches.end()) level["search"] = it->second;
  j["survey"] = survey;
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
