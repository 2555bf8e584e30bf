#pragma once
// An in-memory ScanService with knobs, for the protocol tests, the scenario's
// fake server and the benchmarks. It simulates a scan on a thread (levels
// probed one after the other, events published into the hub), honours pause,
// resume and abort, and lets a test force state or the next failure.

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <thread>

#include "protocol/event_hub.hpp"
#include "protocol/events.hpp"
#include "protocol/plan.hpp"
#include "protocol/scan_service.hpp"

namespace lamina::protocol::testing {

/// A grid-shaped triangle mesh with `triangles` triangles (rounded up to an
/// even count), encoded in `format` (binary little-endian PLY and STL).
std::string make_grid_mesh(MeshFormat format, std::size_t triangles);

/// Reads a posted plan into the plan a scan runs with, from the configured
/// one; an error names the field. protocol-fake-server reads it with the
/// daemon's own [scan] reader (daemon::apply_plan).
using PlanReader = std::function<Result<ScanPlan>(const ScanPlan& configured, const PlanRequest& plan)>;

/// The default reader: takes z_min, z_max, spacing and levels as they are,
/// checks nothing.
Result<ScanPlan> take_plan_fields(const ScanPlan& configured, const PlanRequest& plan);

struct FakeScanOptions {
  int levels = 5;                                ///< levels of the configured plan
  std::chrono::milliseconds level_time{20};      ///< time to "probe" one level
  std::size_t triangles_per_level = 200;         ///< the skin grows by this much per level
  bool run_scans = true;                         ///< false: start_scan only changes state
  /// The configured plan; default: `levels` levels 2 mm apart from z = 1.
  std::optional<ScanPlan> plan{};
  PlanReader plan_reader = take_plan_fields;
};

class FakeScanService : public ScanService {
 public:
  FakeScanService(std::shared_ptr<EventHub> hub, FakeScanOptions options = {});
  ~FakeScanService() override;

  // --- knobs ---
  void set_state(ScanState state, std::string fault_reason = {});
  /// Replaces the mesh (all formats are encoded from the same grid) and bumps the revision.
  void set_mesh_triangles(std::size_t triangles);
  void set_levels(nlohmann::json levels);
  void set_report(nlohmann::json report);
  /// The next call of any method fails with this error (once).
  void fail_next(ServiceErrorKind kind, std::string message);
  void add_warning(std::string warning);
  /// Blocks until the simulated scan thread has finished.
  void wait_for_scan();

  /// The fields of the last plan posted (nullopt: the last start had none).
  std::optional<nlohmann::json> last_plan() const;
  int calls(const std::string& method) const;
  std::size_t mesh_encodings() const { return mesh_encodings_.load(); }

  // --- ScanService ---
  StatusSnapshot status() const override;
  std::uint64_t mesh_revision() const override;
  Result<EncodedMesh> mesh(MeshFormat format) const override;
  Result<nlohmann::json> levels() const override;
  Result<nlohmann::json> level(std::size_t index) const override;
  Result<nlohmann::json> report() const override;
  Result<std::string> start_scan(const std::optional<PlanRequest>& plan) override;
  Result<void> pause() override;
  Result<void> resume() override;
  Result<void> abort() override;
  Result<void> home() override;
  Result<void> stop_machine() override;

 private:
  std::optional<ServiceError> take_failure_locked(const std::string& method) const;
  void publish_state_locked();
  void run_scan(std::uint64_t generation);

  const std::shared_ptr<EventHub> hub_;
  const FakeScanOptions options_;
  const ScanPlan configured_plan_;
  mutable std::mutex mutex_;
  std::condition_variable changed_;
  StatusSnapshot status_;
  std::size_t mesh_triangles_ = 0;
  mutable std::map<MeshFormat, EncodedMesh> mesh_cache_;  ///< one encoding per revision and format
  nlohmann::json levels_ = nlohmann::json::array();
  std::optional<nlohmann::json> report_;
  mutable std::optional<ServiceError> next_failure_;
  std::optional<nlohmann::json> last_plan_;
  mutable std::map<std::string, int> calls_;
  mutable std::atomic<std::size_t> mesh_encodings_{0};
  int scans_started_ = 0;
  bool stopping_ = false;
  std::thread scan_thread_;
};

}  // namespace lamina::protocol::testing
