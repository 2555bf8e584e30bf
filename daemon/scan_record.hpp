#pragma once
// ScanRecord: what the daemon has published about the current scan, shared by
// the scan session (the only writer) and the HTTP server (many readers on io
// threads). Every write also publishes its event into the EventHub, so the
// API's snapshots and the event stream never disagree.
//
//   ScanSession ──level_done(raw, skin)──► ScanRecord ──publish──► EventHub ──► WebSocket clients
//                                             ▲
//                  DaemonService (protocol::ScanService) reads status, mesh, levels, report
//
// When a level lands the skin's mesh is snapshotted as shared pieces (revision
// + 1; O(levels), not O(triangles)); it is assembled into one mesh and encoded
// only when someone asks, once per (revision, format).

#include <array>
#include <cstdint>
#include <filesystem>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "protocol/event_hub.hpp"
#include "protocol/level.hpp"
#include "protocol/plan.hpp"
#include "protocol/scan_service.hpp"
#include "reconstruct/contour_set.hpp"
#include "reconstruct/mesh.hpp"
#include "reconstruct/mesh_check.hpp"
#include "reconstruct/skin.hpp"

namespace lamina::daemon {

class ScanRecord {
public:
  explicit ScanRecord(std::shared_ptr<protocol::EventHub> hub);

  // ---- written by the scan session
  /// Revisions go on from `revision` (the last scan's, served after a
  /// restart), so that no ETag of that scan matches one of the next.
  void continue_revisions(std::uint64_t revision);
  /// A new scan with `plan` in force: clears levels, mesh and warnings (the
  /// revision keeps growing; the device stays as it was).
  void begin_scan(const std::string& scan_id, int levels_planned, const protocol::ScanPlan& plan);
  void set_state(protocol::ScanState state, const std::string& reason = {});
  void set_levels_planned(int levels_planned);
  void level_started(double z);
  /// The scan's accepted hits: its finished levels' and the current level's.
  void set_hits(std::uint64_t count);
  /// A level went into the skin with `hits` accepted hits of its own:
  /// snapshot its contours, the skin's mesh and report; publish level_done,
  /// slab and mesh events.
  void level_done(const reconstruct::RawLevel& level, const reconstruct::Skin& skin, bool refined,
                  std::uint64_t hits);
  /// The skin was finished (capped): a last mesh revision.
  void skin_finished(const reconstruct::Skin& skin);
  void refine(double lower_z, double upper_z, double z, const std::string& reason);
  void warning(const std::string& message);
  /// A level whose hits could not go into the skin (assembly failed, or the
  /// skin refused its contours): a warning, and an entry of the report's
  /// refused_levels, so a mesh without it never passes for a whole one.
  void level_refused(double z, const std::string& reason);
  void set_device(const std::string& device_state);
  /// Which machine the daemon drives (status `device`).
  void set_device_summary(const protocol::DeviceSummary& device);
  /// Where the stylus is (status `device_position`), told on every move and probe.
  void set_stylus(const std::array<double, 3>& position);
  /// The scan's probing figures (report.json and status `probing`, DESIGN.md
  /// section 4.10), its machine time so far and the estimate of what is left.
  void set_probing(nlohmann::json probing, double elapsed_s, std::optional<double> remaining_s);
  /// A move the machine refused: kept (the first few) for the report.
  void refusal(double z, const std::string& message);
  /// How a level was searched (report.json levels[].search).
  void level_search(double z, nlohmann::json search);
  /// Adds `fields` to a level's search entry (the machine time at its end
  /// and the estimate of what was still to go then).
  void annotate_level(double z, const nlohmann::json& fields);
  /// The fence survey's outcome (report.json `survey`).
  void set_survey(nlohmann::json survey);

  // ---- read by the service (any thread)
  protocol::StatusSnapshot status() const;
  std::uint64_t mesh_revision() const;
  /// The current revision assembled into one mesh (O(total): each call
  /// assembles it), nullptr before the first level.
  std::shared_ptr<const reconstruct::TriangleMesh> mesh() const;
  protocol::Result<protocol::EncodedMesh> encoded_mesh(protocol::MeshFormat format) const;
  nlohmann::json levels() const;
  protocol::Result<nlohmann::json> level(std::size_t index) const;
  /// The reconstruction report (reconstruct/report_json.hpp, the form
  /// lamina-reconstruct --report writes) plus the scan's fields: scan_id,
  /// state, hits, refinements, mesh_revision, probing.
  nlohmann::json report() const;

  /// A contour's place in its level's forest, as GET /levels/{i} shows it.
  struct ContourNode {
    int depth = 0;
    int parent = -1;
    bool hole = false;
    double area = 0;          ///< mm^2
  };

private:
  struct LevelEntry {
    double z = 0;
    bool refined = false;
    std::uint64_t hits = 0;
    std::shared_ptr<const reconstruct::LevelVertices> vertices;  ///< the skin's cleaned, oriented contours
    std::vector<ContourNode> contours;                           ///< one per contour of `vertices`
  };
  protocol::LevelPayload level_payload_locked(std::size_t index) const;
  /// What a new revision publishes, taken from the skin outside the lock:
  /// after a level, only the reports that level changed (copying the whole
  /// report per level grew with the skin); after finish, all of them.
  struct SkinSnapshot {
    std::shared_ptr<const reconstruct::SkinMeshSnapshot> mesh;
    std::optional<reconstruct::SkinReport> full;
    std::optional<reconstruct::LevelReport> level;
    /// (lower z, its slab now, or nullopt when no slab starts there any more)
    std::vector<std::pair<double, std::optional<reconstruct::SlabReport>>> slabs;
    bool finished = false;
    long implied_euler_characteristic = 0;
  };
  static SkinSnapshot level_snapshot(const reconstruct::Skin& skin, double z);
  static SkinSnapshot full_snapshot(const reconstruct::Skin& skin);
  void install_locked(SkinSnapshot snapshot);
  reconstruct::SkinReport skin_report_locked() const;

  std::shared_ptr<protocol::EventHub> hub_;
  mutable std::mutex mutex_;
  protocol::StatusSnapshot status_;
  nlohmann::json probing_ = nlohmann::json::object();  ///< the session's figures, all processes of the scan
  nlohmann::json refusals_ = nlohmann::json::array();  ///< {z, message}, the first k_refusals_kept
  std::map<double, nlohmann::json> searches_;          ///< per level z: how it was searched
  nlohmann::json survey_;                              ///< null until the survey ran
  std::map<double, LevelEntry> levels_;  ///< by z
  std::map<double, reconstruct::LevelReport> level_reports_;  ///< the skin's, by z
  std::map<double, reconstruct::SlabReport> slab_reports_;    ///< the skin's, by lower z
  bool skin_finished_ = false;
  long implied_euler_ = 0;
  nlohmann::json refinements_ = nlohmann::json::array();
  nlohmann::json refused_levels_ = nlohmann::json::array();  ///< {z, reason}
  std::shared_ptr<const reconstruct::SkinMeshSnapshot> mesh_;  ///< the current revision's pieces
  std::optional<reconstruct::MeshCheck> check_;  ///< of the finished skin
  mutable std::map<protocol::MeshFormat, protocol::EncodedMesh> encoded_;  ///< by format; entries of older revisions wait for the next GET to free them
};

/// Writes DIR/mesh.ply and DIR/report.json from the record, each through a
/// temporary file renamed into place, so a kill never leaves a partial
/// result under the final name. An error message on failure.
std::optional<std::string> write_results(const ScanRecord& record, const std::filesystem::path& dir);

}  // namespace lamina::daemon
