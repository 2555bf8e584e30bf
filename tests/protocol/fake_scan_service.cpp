#include "tests/protocol/fake_scan_service.hpp"

#include <array>
#include <cmath>
#include <cstring>
#include <string>
#include <vector>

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

FakeScanService::FakeScanService(std::shared_ptr<EventHub> hub, FakeScanOptions options)
    : hub_(std::move(hub)), options_(options) {
  status_.device_state = "idle";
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
  if (hub_) hub_->publish(EventType::mesh, {{"revision", status_.mesh_revision}, {"triangles", triangles}});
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
  if (hub_) hub_->publish(EventType::warning, {{"message", warning}});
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
  nlohmann::json fields = {{"state", to_string(status_.state)},
                           {"scan_id", status_.scan_id},
                           {"levels_planned", status_.levels_planned}};
  if (!status_.fault_reason.empty()) fields["reason"] = status_.fault_reason;
  hub_->publish(EventType::state, std::move(fields));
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

Result<std::string> FakeScanService::start_scan(const std::optional<nlohmann::json>& plan) {
  std::unique_lock lock(mutex_);
  if (auto failure = take_failure_locked("start_scan")) return *failure;
  if (status_.state == ScanState::scanning || status_.state == ScanState::paused ||
      status_.state == ScanState::refining || status_.state == ScanState::homing)
    return ServiceError{ServiceErrorKind::conflict,
                        std::string("a scan is already ") + to_string(status_.state) + ": abort it first"};
  last_plan_ = plan;
  status_.scan_id = "scan-" + std::to_string(++scans_started_);
  status_.levels_planned = plan && plan->contains("levels") ? plan->at("levels").get<int>() : options_.levels;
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
  for (int level = 0; level < status_.levels_planned; ++level) {
    const double z = 1.0 + 2.0 * level;
    status_.current_level_z_mm = z;
    hub_->publish(EventType::level_started, {{"level", level}, {"z", z}, {"levels_planned", status_.levels_planned}});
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
    levels_.push_back({{"index", level}, {"z", z}, {"contours", nlohmann::json::array({{{"points", hits}}})},
                       {"forest", {{"roots", 1}}}, {"transition", level + 1 < status_.levels_planned ? "tube" : "cap"}});
    hub_->publish(EventType::level_done, {{"level", level}, {"z", z}, {"contours", 1}, {"hits", hits}});
    if (level > 0)
      hub_->publish(EventType::slab, {{"lower", level - 1}, {"upper", level}, {"transition", "tube"}, {"ambiguous", false}});
    mesh_triangles_ += options_.triangles_per_level;
    ++status_.mesh_revision;
    mesh_cache_.clear();
    hub_->publish(EventType::mesh, {{"revision", status_.mesh_revision}, {"triangles", mesh_triangles_}});
  }
  status_.current_level_z_mm.reset();
  status_.state = ScanState::done;
  report_ = nlohmann::json{{"scan_id", status_.scan_id},
                           {"slabs", status_.levels_planned > 0 ? status_.levels_planned - 1 : 0},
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
