#include "daemon/scan_session.hpp"

#include <chrono>
#include <ctime>
#include <filesystem>

#include <spdlog/logger.h>

#include "daemon/device_factory.hpp"
#include "daemon/planner.hpp"
#include "daemon/scan_parts.hpp"
#include "daemon/scan_settings.hpp"
#include "daemon/scan_session_internal.hpp"
#include "drivers/sync.hpp"

namespace lamina::daemon {

using protocol::ScanState;
using protocol::ServiceError;
using protocol::ServiceErrorKind;

namespace {

std::string new_scan_id() {
  const auto now = std::chrono::system_clock::now();
  const std::time_t t = std::chrono::system_clock::to_time_t(now);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char text[32];
  std::strftime(text, sizeof text, "scan-%Y%m%d-%H%M%S", &tm);
  return text;
}

}  // namespace

ScanSession::ScanSession(Config config, ScanSessionParts parts)
    : configured_(config), config_(std::move(config)), parts_(std::move(parts)) {}

void ScanSession::adopt_settings(const Config& config) {
  // Only between scans (no worker runs): the walker and the assembler are
  // made from the settings the scan runs with, not those of the file.
  config_.scan = config.scan;
  config_.probe = config.probe;
  parts_.walker = make_walker_factory(config_);
  parts_.assembler = assembler_factory_ ? assembler_factory_(config_) : make_level_assembler(config_);
}

ScanSession::~ScanSession() {
  {
    std::lock_guard lock(mutex_);
    abort_requested_ = true;
  }
  changed_.notify_all();
  if (parts_.device) parts_.device->stop();
  if (worker_.joinable()) worker_.join();
}

ScanState ScanSession::state() const {
  std::lock_guard lock(mutex_);
  return state_;
}

std::filesystem::path ScanSession::scan_dir() const {
  std::lock_guard lock(mutex_);
  return scan_id_.empty() ? std::filesystem::path() : config_.daemon.state_dir / scan_id_;
}

void ScanSession::set_results_dir(std::filesystem::path dir) {
  std::lock_guard lock(mutex_);
  results_dir_ = std::move(dir);
}

namespace {

/// What the session has the machine do in each scan state (status
/// `device_state`, in drivers::DeviceState's words).
std::string device_state_in(ScanState state, drivers::MachineKind kind, const std::string& reason) {
  switch (state) {
    case ScanState::homing: return "homing";
    case ScanState::scanning:
    case ScanState::refining: return kind == drivers::MachineKind::arm ? "streaming" : "probing";
    case ScanState::paused: return "hold";
    case ScanState::fault: return "alarm: " + reason;
    case ScanState::idle:
    case ScanState::done:
    case ScanState::aborted: return "idle";
  }
  return "idle";
}

}  // namespace

void ScanSession::set_state(ScanState state, const std::string& reason) {
  {
    std::lock_guard lock(mutex_);
    state_ = state;
  }
  changed_.notify_all();
  parts_.record->set_device(device_state_in(state, config_.machine.kind, reason));
  parts_.record->set_state(state, reason);
}

std::optional<ServiceError> ScanSession::claim() {
  std::unique_lock lock(mutex_);
  const auto running = [this] {
    return ServiceError{ServiceErrorKind::conflict, state_ == ScanState::fault
                                                        ? "a scan is in fault: resume or abort it first"
                                                        : "a scan is already running: abort it first"};
  };
  if (shutting_down_) return ServiceError{ServiceErrorKind::unavailable, "the daemon is stopping"};
  if (starting_) return ServiceError{ServiceErrorKind::conflict, "another scan is being started"};
  // Done or aborted, its thread still writing the results: not a conflict.
  const bool ending = state_ == ScanState::done || state_ == ScanState::aborted;
  if (busy_ && !ending) return running();
  starting_ = true;
  if (busy_ && !changed_.wait_for(lock, std::chrono::seconds(30), [this] { return !busy_; })) {
    starting_ = false;
    return ServiceError{ServiceErrorKind::conflict, "the last scan is still writing its results: retry shortly"};
  }
  // Commands from here on are for the scan being set up: a stop pauses it
  // at its first step, an abort ends it there.
  pause_requested_ = abort_requested_ = resume_requested_ = false;
  return std::nullopt;
}

void ScanSession::release_claim() {
  {
    std::lock_guard lock(mutex_);
    starting_ = false;
  }
  changed_.notify_all();
}

protocol::Result<std::string> ScanSession::start(const std::optional<protocol::PlanRequest>& plan) {
  // Each scan starts from the configured plan: a posted plan's fields apply
  // to its own scan only, read by the config file's own [scan] reader.
  Config config = configured_;
  if (plan) {
    try {
      config.scan = apply_plan(configured_, *plan);
    } catch (const ConfigError& e) {
      std::string field = e.option();
      if (field.starts_with("scan.")) field.erase(0, 5);
      return ServiceError{e.beyond_machine() ? ServiceErrorKind::unprocessable : ServiceErrorKind::invalid_argument,
                          e.what(), field};
    }
  }
  auto plan_check = LevelPlan::make(config);  // refuses a plan reaching outside the envelope
  if (!plan_check) {
    // The planner's messages may already say so.
    const std::string& why = plan_check.error().message;
    return ServiceError{ServiceErrorKind::unprocessable, why.starts_with("plan refused") ? why : "plan refused: " + why};
  }
  if (auto refused = claim()) return *refused;
  auto fail = [this](ServiceErrorKind kind, std::string message) {
    release_claim();
    return ServiceError{kind, std::move(message)};
  };
  auto run = std::make_unique<Run>();
  run->map = make_search_map(config);
  run->id = new_scan_id();
  run->dir = config.daemon.state_dir / run->id;
  for (int suffix = 2; std::filesystem::exists(run->dir); ++suffix)
    run->dir = config.daemon.state_dir / (run->id + "-" + std::to_string(suffix));
  run->id = run->dir.filename().string();
  for (const auto& level : plan_check->levels()) run->planned.push_back(level.z);
  run->frame = plan_check->frame();
  std::error_code ec;
  std::filesystem::create_directories(run->dir, ec);
  if (ec) return fail(ServiceErrorKind::internal, "cannot create " + run->dir.string() + ": " + ec.message());
  auto journal = Journal::create(run->dir / k_journal_name, parts_.log);
  if (!journal) return fail(ServiceErrorKind::internal, journal.error().message);
  run->journal = std::move(journal).value();
  if (auto r = run->journal->append(journal::ScanStart{run->id, scan_settings(config).dump(), run->planned}); !r)
    return fail(ServiceErrorKind::internal, r.error().message);
  adopt_settings(config);
  const std::string id = run->id;
  parts_.record->begin_scan(run->id, static_cast<int>(run->planned.size()), to_plan(config_.scan));
  launch(std::move(run));
  return id;
}

void ScanSession::launch(std::unique_ptr<Run> run) {
  if (worker_.joinable()) worker_.join();  // the previous scan has ended (busy_ was false at the claim)
  {
    std::lock_guard lock(mutex_);
    busy_ = true;
    starting_ = false;
    scan_id_ = run->id;
    // Not the last scan's done or aborted any more: claim() takes those for
    // a scan writing its results and waits for its thread, which would make
    // a start wait out this whole scan and then start another by itself.
    // run_scan() publishes its own first state at once.
    state_ = ScanState::homing;
  }
  changed_.notify_all();
  worker_ = std::thread([this, run = std::shared_ptr<Run>(std::move(run))] {
    run_scan(*run);
    {
      std::lock_guard lock(mutex_);
      busy_ = false;
    }
    changed_.notify_all();
  });
}

protocol::Result<void> ScanSession::pause() {
  std::lock_guard lock(mutex_);
  if (!busy_ || state_ == ScanState::fault) return ServiceError{ServiceErrorKind::conflict, "no scan is running"};
  pause_requested_ = true;
  return {};
}

protocol::Result<void> ScanSession::resume() {
  {
    std::lock_guard lock(mutex_);
    if (!busy_) return ServiceError{ServiceErrorKind::conflict, "no scan to resume"};
    if (state_ != ScanState::paused && state_ != ScanState::fault)
      return ServiceError{ServiceErrorKind::conflict, "the scan is not paused"};
    pause_requested_ = false;
    resume_requested_ = true;
  }
  changed_.notify_all();
  return {};
}

protocol::Result<void> ScanSession::abort() {
  std::filesystem::path dir;
  {
    std::lock_guard lock(mutex_);
    if (busy_ || starting_) {
      abort_requested_ = true;
    } else if (state_ == ScanState::fault && !scan_id_.empty()) {
      // The scan ended in a fault no thread waits on (the journal, the
      // skin's finish, or its results failed): end it here.
      dir = config_.daemon.state_dir / scan_id_;
    } else {
      return ServiceError{ServiceErrorKind::conflict, "no scan is running"};
    }
  }
  if (!dir.empty()) {
    set_state(ScanState::aborted, "aborted by the operator after a fault");
    if (auto error = write_results(*parts_.record, dir)) {
      if (parts_.log) parts_.log->error("cannot write the aborted scan's results to {}: {}", dir.string(), *error);
      return ServiceError{ServiceErrorKind::internal, "aborted, but its results could not be written: " + *error};
    }
    if (parts_.log) parts_.log->info("wrote the aborted scan's {} and {}", (dir / "mesh.ply").string(), (dir / "report.json").string());
    return {};
  }
  changed_.notify_all();
  parts_.device->stop();
  return {};
}

protocol::Result<void> ScanSession::home() {
  {
    std::lock_guard lock(mutex_);
    if (busy_ || starting_) return ServiceError{ServiceErrorKind::conflict, "a scan is running: pause or abort it first"};
  }
  // Homing runs on the device's executor; the handler only logs the result.
  auto log = parts_.log;
  parts_.device->home([log](drivers::Result<drivers::Vec3> r) {
    if (!r && log) log->warn("homing failed: {}", r.error().message);
  });
  return {};
}

protocol::Result<void> ScanSession::stop_machine() {
  {
    std::lock_guard lock(mutex_);
    if (busy_ || starting_) pause_requested_ = true;  // the interrupted level is re-probed on resume
  }
  parts_.device->stop();
  return {};
}

void ScanSession::shutdown() {
  {
    std::lock_guard lock(mutex_);
    shutting_down_ = true;
    abort_requested_ = true;
  }
  changed_.notify_all();
  parts_.device->stop();
  if (worker_.joinable()) worker_.join();
}

ScanState ScanSession::wait() {
  std::unique_lock lock(mutex_);
  changed_.wait(lock, [this] { return !busy_ && !starting_; });
  return state_;
}

bool ScanSession::checkpoint() {
  std::unique_lock lock(mutex_);
  if (pause_requested_ && !abort_requested_) {
    const ScanState before = state_;
    lock.unlock();
    set_state(ScanState::paused);
    lock.lock();
    changed_.wait(lock, [this] { return !pause_requested_ || abort_requested_; });
    resume_requested_ = false;
    if (!abort_requested_) {
      lock.unlock();
      set_state(before == ScanState::paused ? ScanState::scanning : before);
      lock.lock();
    }
  }
  return !abort_requested_;
}

bool ScanSession::fault(Run& run, const drivers::Error& raised) {
  {
    std::lock_guard lock(mutex_);
    if (abort_requested_) return false;
    if (pause_requested_ && raised.code == drivers::DeviceError::stopped) return true;  // machine/stop: re-probe
  }
  drivers::Error error = raised;
  if (error.code == drivers::DeviceError::not_open) {
    auto opened = drivers::wait<void>([&](auto handler) { parts_.device->open(handler); });
    if (opened) {
      if (parts_.log) parts_.log->info("machine: {}", parts_.device->info().name);
      parts_.record->set_device_summary(device_summary(config_, parts_.device->info()));
      return true;
    }
    error = opened.error();
  }
  journal_probing(run);
  (void)run.journal->append(journal::Fault{error.code.value(), error.message});
  (void)run.journal->sync();
  if (parts_.log) parts_.log->error("device fault: {}", error.message);
  set_state(ScanState::fault, error.message);
  std::unique_lock lock(mutex_);
  changed_.wait(lock, [this] { return resume_requested_ || abort_requested_; });
  resume_requested_ = false;
  if (abort_requested_) return false;
  lock.unlock();
  auto cleared = drivers::wait<void>([&](auto handler) { parts_.device->clear_alarm(handler); });
  if (!cleared && parts_.log) parts_.log->warn("clear alarm: {}", cleared.error().message);
  set_state(ScanState::scanning);
  return true;
}

}  // namespace lamina::daemon
