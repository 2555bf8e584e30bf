#include "tests/protocol/fake_scan_service.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <string>
#include <vector>

#include "protocol/level.hpp"

namespace lamina::protocol::testing {

namespace {

template <class T>
void append_binary(std::string& out, T value) {
  char bytes[sizeof(T)];
  std::memcpy(bytes, &value, sizeof(T));  // x86/arm little-endian hosts only, as the tests run
  out.append(bytes, sizeof(T));
}

}  // namespace

std::string make_grid_mesh(MeshFormat format, std::size_t triangles) {
  const std::size_t quads = std::max<std::size_t>(1, (triangles + 1) / 2);
  const std::size_t columns = static_cast<std::size_t>(std::ceil(std::sqrt(static_cast<double>(quads))));
  const std::size_t rows = (quads + columns - 1) / columns;
  const std::size_t vertex_columns = columns + 1;
  const std::size_t vertex_count = vertex_columns * (rows + 1);
  std::vector<std::array<std::uint32_t, 3>> faces;
  faces.reserve(quads * 2);
  for (std::size_t q = 0; q < quads; ++q) {
    const auto r = static_cast<std::uint32_t>(q / columns), c = static_cast<std::uint32_t>(q % columns);
    const auto vc = static_cast<std::uint32_t>(vertex_columns);
    const std::uint32_t a = r * vc + c, b = a + 1, d = a + vc, e = d + 1;
    faces.push_back({a, b, e});
    faces.push_back({a, e, d});
  }
  const auto vertex = [&](std::size_t index) {
    return std::array<float, 3>{static_cast<float>(index % vertex_columns), static_cast<float>(index / vertex_columns),
                                0.5f * static_cast<float>((index * 7) % 3)};
  };
  std::string out;
  switch (format) {
    case MeshFormat::ply: {
      out = "ply\nformat binary_little_endian 1.0\ncomment lamina fake grid\nelement vertex " +
            std::to_string(vertex_count) + "\nproperty float x\nproperty float y\nproperty float z\nelement face " +
            std::to_string(faces.size()) + "\nproperty list uchar int vertex_indices\nend_header\n";
      out.reserve(out.size() + vertex_count * 12 + faces.size() * 13);
      for (std::size_t i = 0; i < vertex_count; ++i)
        for (float coordinate : vertex(i)) append_binary(out, coordinate);
      for (const auto& face : faces) {
        out.push_back(3);
        for (std::uint32_t index : face) append_binary(out, static_cast<std::int32_t>(index));
      }
      break;
    }
    case MeshFormat::stl: {
      out.assign(80, '\0');
      out.replace(0, 14, "lamina fake st");
      append_binary(out, static_cast<std::uint32_t>(faces.size()));
      for (const auto& face : faces) {
        for (int i = 0; i < 3; ++i) append_binary(out, 0.0f);
        for (std::uint32_t index : face)
          for (float coordinate : vertex(index)) append_binary(out, coordinate);
        append_binary(out, std::uint16_t{0});
      }
      break;
    }
    case MeshFormat::obj:
    case MeshFormat::off: {
      const bool obj = format == MeshFormat::obj;
      out = obj ? "# lamina fake grid\n"
                : "OFF\n" + std::to_string(vertex_count) + " " + std::to_string(faces.size()) + " 0\n";
      for (std::size_t i = 0; i < vertex_count; ++i) {
        const auto p = vertex(i);
        out += (obj ? "v " : "") + std::to_string(p[0]) + " " + std::to_string(p[1]) + " " + std::to_string(p[2]) + "\n";
      }
      for (const auto& face : faces) {
        const std::uint32_t base = obj ? 1 : 0;
        out += (obj ? "f " : "3 ") + std::to_string(face[0] + base) + " " + std::to_string(face[1] + base) + " " +
               std::to_string(face[2] + base) + "\n";
      }
      break;
    }
  }
  return out;
}

Result<ScanPlan> take_plan_fields(const ScanPlan& configured, const PlanRequest& plan) {
  ScanPlan out = configured;
  const auto& f = plan.fields;
  if (f.contains("z_min") && f["z_min"].is_number()) out.z_min = f["z_min"].get<double>();
  if (f.contains("z_max") && f["z_max"].is_number()) out.z_max = f["z_max"].get<double>();
  if (f.contains("levels") && f["levels"].is_number_integer()) out.levels = f["levels"].get<int>(), out.spacing.reset();
  if (f.contains("spacing") && f["spacing"].is_number()) out.spacing = f["spacing"].get<double>(), out.levels.reset();
  return out;
}

namespace {

ScanPlan configured_plan(const FakeScanOptions& options) {
  if (options.plan) return *options.plan;
  ScanPlan plan;
  plan.levels = std::max(1, options.levels);
  plan.z_min = 1;
  plan.z_max = 1 + 2.0 * std::max(1, options.levels - 1);
  return plan;
}

}  // namespace

FakeScanService::FakeScanService(std::shared_ptr<EventHub> hub, FakeScanOptions options)
    : hub_(std::move(hub)), options_(std::move(options)), configured_plan_(configured_plan(options_)) {
  status_.device_state = "idle";
  status_.device = {"table", "fake", "in-memory", "protocol fake scan service"};
  status_.device_position = std::array<double, 3>{0, 0, 150};
}

FakeScanService::~FakeScanService() {
  {
    std::lock_guard lock(mutex_);
    stopping_ = true;
  }
  changed_.notify_all();
  if (scan_thread_.joinable()) scan_thread_.join();
}

void FakeScanService::set_state(ScanState state, std::string fault_reason) {
  std::lock_guard lock(mutex_);
  status_.state = state;
  status_.fault_reason = std::move(fault_reason);
  publish_state_locked();
  changed_.notify_all();
}

void FakeScanService::set_mesh_triangles(std::size_t triangles) {
  std::lock_guard lock(mutex_);
  mesh_triangles_ = triangles;
  ++status_.mesh_revision;
  mesh_cache_.clear();
  if (hub_) hub_->publish(MeshEvent{status_.mesh_revision, triangles, std::nullopt});
}

void FakeScanService::set_levels(nlohmann::json levels) {
  std::lock_guard lock(mutex_);
  levels_ = std::move(levels);
}

void FakeScanService::set_report(nlohmann::json report) {
  std::lock_guard lock(mutex_);
  report_ = std::move(report);
}

void FakeScanService::fail_next(ServiceErrorKind kind, std::string message) {
  std::lock_guard lock(mutex_);
  next_failure_ = ServiceError{kind, std::move(message)};
}

void FakeScanService::add_warning(std::string warning) {
  std::lock_guard lock(mutex_);
  status_.warnings.push_back(warning);
  if (hub_) hub_->publish(WarningEvent{warning});
}

void FakeScanService::wait_for_scan() {
  std::unique_lock lock(mutex_);
  changed_.wait(lock, [&] {
    return status_.state != ScanState::scanning && status_.state != ScanState::paused &&
           status_.state != ScanState::homing;
  });
}

std::optional<nlohmann::json> FakeScanService::last_plan() const {
  std::lock_guard lock(mutex_);
  return last_plan_;
}

int FakeScanService::calls(const std::string& method) const {
  std::lock_guard lock(mutex_);
  const auto it = calls_.find(method);
  return it == calls_.end() ? 0 : it->second;
}

std::optional<ServiceError> FakeScanService::take_failure_locked(const std::string& method) const {
  ++calls_[method];
  std::optional<ServiceError> failure;
  failure.swap(next_failure_);
  return failure;
}

void FakeScanService::publish_state_locked() {
  if (!hub_) return;
  hub_->publish(StateEvent{status_.state, status_.scan_id, status_.levels_planned, status_.fault_reason});
}

StatusSnapshot FakeScanService::status() const {
  std::lock_guard lock(mutex_);
  ++calls_["status"];
  return status_;
}

std::uint64_t FakeScanService::mesh_revision() const {
  std::lock_guard lock(mutex_);
  return status_.mesh_revision;
}

Result<EncodedMesh> FakeScanService::mesh(MeshFormat format) const {
  std::lock_guard lock(mutex_);
  if (auto failure = take_failure_locked("mesh")) return *failure;
  if (status_.mesh_revision == 0) return ServiceError{ServiceErrorKind::not_found, "no mesh yet: start a scan"};
  auto& cached = mesh_cache_[format];
  if (!cached.bytes || cached.revision != status_.mesh_revision) {
    cached.revision = status_.mesh_revision;
    cached.bytes = std::make_shared<const std::string>(make_grid_mesh(format, mesh_triangles_));
    ++mesh_encodings_;
  }
  return cached;
}

Result<nlohmann::json> FakeScanService::levels() const {
  std::lock_guard lock(mutex_);
  if (auto failure = take_failure_locked("levels")) return *failure;
  return levels_;
}

Result<nlohmann::json> FakeScanService::level(std::size_t index) const {
  std::lock_guard lock(mutex_);
  if (auto failure = take_failure_locked("level")) return *failure;
  if (index >= levels_.size())
    return ServiceError{ServiceErrorKind::not_found,
                        "no level " + std::to_string(index) + " (" + std::to_string(levels_.size()) + " levels)"};
  return levels_[index];
}

Result<nlohmann::json> FakeScanService::report() const {
  std::lock_guard lock(mutex_);
  if (auto failure = take_failure_locked("report")) return *failure;
  if (!report_) return ServiceError{ServiceErrorKind::not_found, "no report yet: the scan has not finished"};
  return *report_;
}

Result<std::string> FakeScanService::start_scan(const std::optional<PlanRequest>& plan) {
  std::unique_lock lock(mutex_);
  if (auto failure = take_failure_locked("start_scan")) return *failure;
  if (status_.state == ScanState::scanning || status_.state == ScanState::paused ||
      status_.state == ScanState::refining || status_.state == ScanState::homing)
    return ServiceError{ServiceErrorKind::conflict,
                        std::string("a scan is already ") + to_string(status_.state) + ": abort it first"};
  // As the daemon: each scan starts from the configured plan.
  ScanPlan applied = configured_plan_;
  if (plan) {
    auto read = options_.plan_reader(configured_plan_, *plan);
    if (!read) return read.error();
    applied = std::move(read).value();
  }
  last_plan_ = plan ? std::optional<nlohmann::json>(plan->fields) : std::nullopt;
  status_.plan = applied;
  status_.scan_id = "scan-" + std::to_string(++scans_started_);
  status_.levels_planned =
      applied.levels ? *applied.levels
                     : 1 + static_cast<int>((applied.z_max - applied.z_min) / applied.spacing.value_or(1.0) + 1e-9);
  status_.machine_time_s = 0;
  status_.remaining_machine_time_s.reset();
  status_.levels_done = 0;
  status_.hits = 0;
  status_.state = ScanState::scanning;
  status_.fault_reason.clear();
  levels_ = nlohmann::json::array();
  report_.reset();
  publish_state_locked();
  const std::string id = status_.scan_id;
  if (options_.run_scans) {
    const auto generation = static_cast<std::uint64_t>(scans_started_);
    std::thread previous = std::move(scan_thread_);
    lock.unlock();
    if (previous.joinable()) previous.join();  // already finished: the state was not running
    lock.lock();
    scan_thread_ = std::thread([this, generation] { run_scan(generation); });
  }
  return id;
}

void FakeScanService::run_scan(std::uint64_t generation) {
  std::unique_lock lock(mutex_);
  const auto is_current = [&] { return static_cast<std::uint64_t>(scans_started_) == generation; };
  const ScanPlan plan = *status_.plan;
  const int planned = status_.levels_planned;
  const double step = planned > 1 ? (plan.z_max - plan.z_min) / (planned - 1) : 0;
  // A machine second per hit, so watch has machine time to show.
  constexpr double k_seconds_per_hit = 1.0;
  for (int level = 0; level < planned; ++level) {
    const double z = plan.z_min + step * level;
    status_.current_level_z_mm = z;
    status_.device_position = std::array<double, 3>{100, 100, z};
    const auto index = static_cast<std::size_t>(level);
    hub_->publish(LevelStartedEvent{index, z, planned});
    // Probing: wait the level time, longer while paused; abort ends it.
    const auto deadline = std::chrono::steady_clock::now() + options_.level_time;
    for (;;) {
      if (stopping_ || !is_current() || status_.state == ScanState::aborted) return;
      if (status_.state == ScanState::paused) {
        changed_.wait(lock);
        continue;
      }
      if (changed_.wait_until(lock, deadline) == std::cv_status::timeout && status_.state == ScanState::scanning) break;
    }
    const int hits = 40 + level;
    status_.hits += static_cast<std::uint64_t>(hits);
    status_.levels_done = level + 1;
    status_.machine_time_s += k_seconds_per_hit * hits;
    status_.remaining_machine_time_s = status_.machine_time_s / (level + 1) * (planned - level - 1);
    LevelPayload payload;
    payload.index = index;
    payload.z = z;
    payload.hits = static_cast<std::uint64_t>(hits);
    ContourPayload square;
    square.points = {{90, 90}, {110, 90}, {110, 110}, {90, 110}};
    square.area_mm2 = 400;
    payload.contours = {square};
    if (level + 1 < planned) payload.transition_above = TransitionAbove{{"tube"}, false, z + step};
    levels_.push_back(payload);
    hub_->publish(LevelDoneEvent{index, z, 1, static_cast<std::uint64_t>(hits), status_.hits, false,
                                 status_.machine_time_s, status_.remaining_machine_time_s});
    if (level > 0) hub_->publish(SlabEvent{index - 1, index, z - step, z, {"tube"}, false});
    mesh_triangles_ += options_.triangles_per_level;
    ++status_.mesh_revision;
    mesh_cache_.clear();
    hub_->publish(MeshEvent{status_.mesh_revision, mesh_triangles_, std::nullopt});
  }
  status_.current_level_z_mm.reset();
  status_.remaining_machine_time_s = 0.0;
  status_.state = ScanState::done;
  report_ = nlohmann::json{{"scan_id", status_.scan_id},
                           {"slabs", planned > 0 ? planned - 1 : 0},
                           {"ambiguous_slabs", nlohmann::json::array()},
                           {"refinements", 0},
                           {"topology", {{"components", 1}, {"genus", 0}, {"closed", true}}}};
  publish_state_locked();
  changed_.notify_all();
}

Result<void> FakeScanService::pause() {
  std::lock_guard lock(mutex_);
  if (auto failure = take_failure_locked("pause")) return *failure;
  if (status_.state != ScanState::scanning) return ServiceError{ServiceErrorKind::conflict, "no scan is running"};
  status_.state = ScanState::paused;
  publish_state_locked();
  changed_.notify_all();
  return {};
}

Result<void> FakeScanService::resume() {
  std::lock_guard lock(mutex_);
  if (auto failure = take_failure_locked("resume")) return *failure;
  if (status_.state != ScanState::paused) return ServiceError{ServiceErrorKind::conflict, "the scan is not paused"};
  status_.state = ScanState::scanning;
  publish_state_locked();
  changed_.notify_all();
  return {};
}

Result<void> FakeScanService::abort() {
  std::lock_guard lock(mutex_);
  if (auto failure = take_failure_locked("abort")) return *failure;
  if (status_.state != ScanState::scanning && status_.state != ScanState::paused)
    return ServiceError{ServiceErrorKind::conflict, "no scan to abort"};
  status_.state = ScanState::aborted;
  publish_state_locked();
  changed_.notify_all();
  return {};
}

Result<void> FakeScanService::home() {
  std::lock_guard lock(mutex_);
  if (auto failure = take_failure_locked("home")) return *failure;
  if (status_.state == ScanState::scanning || status_.state == ScanState::paused)
    return ServiceError{ServiceErrorKind::conflict, "cannot home during a scan"};
  status_.device_state = "homed";
  return {};
}

Result<void> FakeScanService::stop_machine() {
  std::lock_guard lock(mutex_);
  if (auto failure = take_failure_locked("stop_machine")) return *failure;
  status_.device_state = "stopped";
  return {};
}

}  // namespace lamina::protocol::testing
