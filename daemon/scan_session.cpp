#include "daemon/scan_session.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <map>
#include <set>
#include <span>
#include <tuple>
#include <utility>
#include <variant>

#include <spdlog/logger.h>

#include "daemon/level_assembly.hpp"
#include "daemon/planner.hpp"
#include "daemon/scan_parts.hpp"
#include "daemon/scan_settings.hpp"
#include "drivers/sync.hpp"
#include "reconstruct/skin.hpp"
#include "sim/sim_device.hpp"

namespace lamina::daemon {

using protocol::ScanState;
using protocol::ServiceError;
using protocol::ServiceErrorKind;

namespace {

constexpr const char* k_journal_name = "journal.lj";

drivers::Vec3 minus(const drivers::Vec3& a, const drivers::Vec3& b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
drivers::Vec3 plus_scaled(const drivers::Vec3& a, const drivers::Vec3& d, double s) {
  return {a.x + d.x * s, a.y + d.y * s, a.z + d.z * s};
}
drivers::Vec3 unit(const drivers::Vec3& v) {
  const double n = std::sqrt(v.x * v.x + v.y * v.y + v.z * v.z);
  return n > 0 ? drivers::Vec3{v.x / n, v.y / n, v.z / n} : drivers::Vec3{0, 0, 0};
}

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

struct ScanSession::Level {
  std::uint32_t id = 0;
  double z = 0;
  int depth = 0;            ///< refinement depth: 0 for planned levels
  bool refined = false;
  std::vector<journal::Hit> hits;
};

namespace {

/// A level in the skin as later levels need it: where its hits touched
/// (the walker's seeds for the level above). Not its journal records: a
/// scan of 1,000 levels of 1,000 hits would hold 56 MB of them.
struct DoneLevel {
  std::vector<drivers::Vec3> hits;  ///< ball centres, machine mm
};

DoneLevel done_level(const std::vector<journal::Hit>& hits) {
  DoneLevel done;
  done.hits.reserve(hits.size());
  for (const auto& hit : hits) done.hits.push_back(hit.position);
  return done;
}

}  // namespace

struct ScanSession::Run {
  std::string id;
  std::filesystem::path dir;
  std::vector<double> planned;
  PlaneFrame frame;                      ///< of the sweep normal
  std::unique_ptr<Journal> journal;
  reconstruct::Skin skin;
  std::map<double, DoneLevel> done;      ///< levels in the skin, by z
  std::set<double> refused;              ///< levels probed whole that the skin refused (not probed again)
  std::uint32_t next_refined_id = 0;
  std::chrono::steady_clock::time_point started = std::chrono::steady_clock::now();
  std::optional<double> sim_started_s;   ///< the in-process machine's clock when the run (re)started
  std::unique_ptr<TraceStream> trace;    ///< arms: the operator's traces
  std::unique_ptr<StylusMotion> motion;  ///< tables: where the stylus may go
};

ScanSession::ScanSession(Config config, ScanSessionParts parts) : config_(std::move(config)), parts_(std::move(parts)) {}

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

void ScanSession::set_state(ScanState state, const std::string& reason) {
  {
    std::lock_guard lock(mutex_);
    state_ = state;
  }
  changed_.notify_all();
  parts_.record->set_state(state, reason);
}

protocol::Result<std::string> ScanSession::start(const std::optional<nlohmann::json>& plan) {
  Config config = config_;
  if (plan) {
    // The plan overrides the configured [scan] fields it names (validated by
    // protocol::validate_plan before it gets here).
    const auto& p = *plan;
    if (p.contains("z_min")) config.scan.z_min = p["z_min"].get<double>();
    if (p.contains("z_max")) config.scan.z_max = p["z_max"].get<double>();
    if (p.contains("spacing")) config.scan.spacing = p["spacing"].get<double>(), config.scan.levels.reset();
    if (p.contains("levels")) config.scan.levels = p["levels"].get<int>(), config.scan.spacing.reset();
    if (p.contains("point_spacing")) config.scan.point_spacing = p["point_spacing"].get<double>();
    if (p.contains("adaptive")) config.scan.adaptive = p["adaptive"].get<bool>();
    if (p.contains("max_refine_depth")) config.scan.max_refine_depth = p["max_refine_depth"].get<int>();
  }
  if (!(config.scan.z_min < config.scan.z_max))
    return ServiceError{ServiceErrorKind::unprocessable, "plan refused: z_min must be below z_max"};
  auto plan_check = LevelPlan::make(config);  // refuses a plan reaching outside the envelope
  if (!plan_check) return ServiceError{ServiceErrorKind::unprocessable, "plan refused: " + plan_check.error().message};
  auto run = std::make_unique<Run>();
  {
    std::lock_guard lock(mutex_);
    if (busy_) return ServiceError{ServiceErrorKind::conflict, "a scan is already running: abort it first"};
  }
  run->id = new_scan_id();
  run->dir = config.daemon.state_dir / run->id;
  for (int suffix = 2; std::filesystem::exists(run->dir); ++suffix)
    run->dir = config.daemon.state_dir / (run->id + "-" + std::to_string(suffix));
  run->id = run->dir.filename().string();
  for (const auto& level : plan_check->levels()) run->planned.push_back(level.z);
  run->frame = plan_check->frame();
  std::error_code ec;
  std::filesystem::create_directories(run->dir, ec);
  if (ec) return ServiceError{ServiceErrorKind::internal, "cannot create " + run->dir.string() + ": " + ec.message()};
  auto journal = Journal::create(run->dir / k_journal_name, parts_.log);
  if (!journal) return ServiceError{ServiceErrorKind::internal, journal.error().message};
  run->journal = std::move(journal).value();
  if (auto r = run->journal->append(journal::ScanStart{run->id, scan_settings(config).dump(), run->planned}); !r)
    return ServiceError{ServiceErrorKind::internal, r.error().message};
  adopt_settings(config);
  const std::string id = run->id;
  parts_.record->begin_scan(run->id, static_cast<int>(run->planned.size()));
  launch(std::move(run));
  return id;
}

void ScanSession::launch(std::unique_ptr<Run> run) {
  if (worker_.joinable()) worker_.join();  // the previous scan has ended (busy_ was false)
  {
    std::lock_guard lock(mutex_);
    busy_ = true;
    pause_requested_ = abort_requested_ = resume_requested_ = false;
    scan_id_ = run->id;
  }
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
  {
    std::lock_guard lock(mutex_);
    if (!busy_) return ServiceError{ServiceErrorKind::conflict, "no scan is running"};
    abort_requested_ = true;
  }
  changed_.notify_all();
  parts_.device->stop();
  return {};
}

protocol::Result<void> ScanSession::home() {
  {
    std::lock_guard lock(mutex_);
    if (busy_) return ServiceError{ServiceErrorKind::conflict, "a scan is running: pause or abort it first"};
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
    if (busy_) pause_requested_ = true;  // the interrupted level is re-probed on resume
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
  changed_.wait(lock, [this] { return !busy_; });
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
      return true;
    }
    error = opened.error();
  }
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

StylusMotion& ScanSession::motion(Run& run) {
  if (!run.motion) {
    run.motion = std::make_unique<StylusMotion>(*parts_.device, config_.machine.clearance_z,
                                                config_.machine.travel_feed_mm_per_min);
    run.motion->on_position([record = parts_.record](const drivers::Vec3& p) { record->set_stylus({p.x, p.y, p.z}); });
  }
  return *run.motion;
}

bool ScanSession::probe_once(Run& run, const ProbeMove& probe_move, ProbeReport& report) {
  auto& stylus = motion(run);
  const double touch_feed = config_.probe.touch_feed_mm_per_min;
  const double clearance = config_.machine.clearance_z - 1e-6;
  // Contact where the planner expected free space is the planner's business
  // (it tries elsewhere), not a fault: clear the alarm and say "blocked".
  auto blocked = [&](const drivers::Error& error) {
    if (error.code != drivers::DeviceError::probe_in_contact) return false;
    (void)drivers::wait<void>([&](auto handler) { parts_.device->clear_alarm(handler); });
    report = ProbeReport{ProbeReport::Kind::blocked, {}};
    return true;
  };
  const auto& travel = probe_move.travel;
  while (true) {
    drivers::Result<void> failure{};
    // A move that starts at clearance height rises there first, straight up
    // where that is known free, else guarded, else back the way it came: a
    // slanted climb from beside the part could cut through an overhang.
    if (!travel.empty() && travel.front().z >= clearance) failure = stylus.rise(travel.front().z);
    for (std::size_t i = 0; i < travel.size() && failure.ok(); ++i) {
      const auto& waypoint = travel[i];
      // Guarded: the last leg, which approaches the part (an unexpected
      // contact there tells the planner "blocked", and it goes elsewhere),
      // and the first one below clearance height, from wherever the last
      // probe left the stylus. The others follow free lines.
      const bool approach = i + 1 == travel.size() && i > 0;
      if (approach || (i == 0 && waypoint.z < clearance)) {
        auto guarded = stylus.guarded(waypoint, approach ? touch_feed : config_.machine.travel_feed_mm_per_min);
        if (guarded && guarded->touched) {
          report = ProbeReport{ProbeReport::Kind::blocked, guarded->position, true};
          return true;
        }
        if (!guarded) failure = guarded.error();
      } else if (auto r = stylus.move(waypoint); !r) {
        failure = r.error();
      }
    }
    if (!failure.ok() && blocked(failure.error())) return true;
    if (failure.ok()) {
      auto probed = stylus.probe(probe_move.target, touch_feed);
      if (probed) {
        const auto& outcome = probed.value();
        if (!travel.empty()) {
          // Back to where the probe move started, along the probe line (a
          // touch backs off along the approach first): that segment was
          // free, so the next travel starts in free air, never at the far
          // end of a miss under an overhang.
          const auto& start = travel.back();
          drivers::Result<drivers::Vec3> back = start;
          if (outcome.touched)
            back = stylus.move(plus_scaled(outcome.position, unit(minus(start, outcome.position)),
                                           config_.probe.retract));
          if (back) back = stylus.move(start);
          if (!back && !blocked(back.error())) {
            if (!fault(run, back.error())) return false;
            if (!checkpoint()) return false;
          }
        }
        report = ProbeReport{outcome.touched ? ProbeReport::Kind::touched : ProbeReport::Kind::missed, outcome.position};
        return true;
      }
      if (blocked(probed.error())) return true;
      failure = probed.error();
    }
    if (!fault(run, failure.error())) return false;
    if (!checkpoint()) return false;
    // Resumed after a fault or a stop: retry the same move.
  }
}

bool ScanSession::scan_level(Run& run, Level& level) {
  level.hits.clear();
  if (auto r = run.journal->append(journal::LevelStart{level.id, level.z}); !r) {
    set_state(ScanState::fault, r.error().message);
    return false;
  }
  parts_.record->level_started(level.z);
  // The scan's hits are those of its finished levels and of this one: a
  // level probed again (after a stop, a fault or a restart) counts once.
  std::uint64_t finished_hits = 0;
  for (const auto& [z, done] : run.done) finished_hits += done.hits.size();
  parts_.record->set_hits(finished_hits);
  const bool walked = config_.scan.strategy == ScanStrategy::trace ? trace_level(run, level, finished_hits)
                                                                   : walk_level(run, level, finished_hits);
  if (!walked) return false;
  // The level's fsync waits until its mesh is published (settle_journal).
  (void)run.journal->append_sync_owed(journal::LevelEnd{level.id, static_cast<std::uint32_t>(level.hits.size())});
  return true;
}

bool ScanSession::walk_level(Run& run, Level& level, std::uint64_t finished_hits) {
  std::vector<drivers::Vec3> below;
  if (auto it = run.done.lower_bound(level.z); it != run.done.begin()) {
    below = std::prev(it)->second.hits;
  }
  while (true) {
    auto walker = parts_.walker(level.z, below);
    std::uint32_t sequence = 0;
    std::size_t touches = 0, misses = 0, blocks = 0;
    while (auto probe_move = walker->next()) {
      if (!checkpoint()) return false;
      ProbeReport outcome;
      if (!probe_once(run, *probe_move, outcome)) return false;
      const bool touched = outcome.kind == ProbeReport::Kind::touched;
      touches += touched;
      misses += outcome.kind == ProbeReport::Kind::missed;
      blocks += outcome.kind == ProbeReport::Kind::blocked;
      if (parts_.log)
        parts_.log->trace("level {} probe to ({:.3f}, {:.3f}, {:.3f}): {} at ({:.3f}, {:.3f}, {:.3f})", level.z,
                          probe_move->target.x, probe_move->target.y, probe_move->target.z,
                          touched ? "touched" : outcome.kind == ProbeReport::Kind::missed ? "missed" : "blocked",
                          outcome.position.x, outcome.position.y, outcome.position.z);
      parts_.record->count_probe(touched);
      if (!walker->report(outcome)) continue;
      const auto& d = probe_move->direction;
      const drivers::Vec3 direction{d.x * run.frame.u.x + d.y * run.frame.v.x, d.x * run.frame.u.y + d.y * run.frame.v.y,
                                    d.x * run.frame.u.z + d.y * run.frame.v.z};
      journal::Hit hit{level.id, sequence++, outcome.position, direction};
      if (auto r = run.journal->append(hit); !r) {  // journaled before it is used
        set_state(ScanState::fault, r.error().message);
        return false;
      }
      level.hits.push_back(hit);
      parts_.record->set_hits(finished_hits + level.hits.size());
    }
    leave_level(run, level.z, walker->leave());
    if (touches > 0 || misses > 0 || blocks == 0) return true;
    // Not one probe move got as far as probing: the stylus cannot get out
    // to the part from where it stands, or the search region lies inside
    // the part. An empty level here would be a lie (and every later level
    // the same): stop until the operator sees to it.
    auto status = drivers::wait<drivers::DeviceStatus>([&](auto handler) { parts_.device->query_status(handler); });
    char text[400];
    std::snprintf(text, sizeof text,
                  "level z=%.3f: all %zu probe moves were blocked before they reached their start: the stylus "
                  "cannot get out to the part from (%.3f, %.3f, %.3f), or the search region lies inside the part; "
                  "move it clear or correct scan.region_min / region_max, and resume",
                  level.z, blocks, status ? status->position.x : NAN, status ? status->position.y : NAN,
                  status ? status->position.z : NAN);
    if (!fault(run, drivers::make_error(drivers::DeviceError::alarm, text))) return false;
    if (!checkpoint()) return false;
    motion(run).forget();  // the operator moved it
  }
}

void ScanSession::leave_level(Run& run, double z, const std::vector<drivers::Vec3>& way) {
  // Out the way the walker came in, so the climb to clearance is free (a
  // hole that narrows upward, an overhang). The first leg, from wherever the
  // last probe left the stylus, is guarded; when it or any other is blocked,
  // back along the trail. A failure here costs no data: the next level's
  // first move rises from wherever the stylus is, by the same rules.
  auto& stylus = motion(run);
  auto warn = [&](const std::string& what) {
    if (parts_.log) parts_.log->warn("level {}: leaving the part: {}", z, what);
    (void)drivers::wait<void>([&](auto handler) { parts_.device->clear_alarm(handler); });
  };
  bool retrace = false;
  for (std::size_t i = 0; i < way.size() && !retrace; ++i) {
    if (i == 0) {
      auto r = stylus.guarded(way[i], config_.machine.travel_feed_mm_per_min);
      if (r && !r->touched) continue;
      if (!r && r.error().code != drivers::DeviceError::probe_in_contact) return warn(r.error().message);
    } else {
      auto r = stylus.move(way[i]);
      if (r) continue;
      if (r.error().code != drivers::DeviceError::probe_in_contact) return warn(r.error().message);
    }
    if (parts_.log) parts_.log->debug("level {}: the way out is blocked: back along the stylus's trail", z);
    retrace = true;
  }
  if (!retrace) return;
  (void)drivers::wait<void>([&](auto handler) { parts_.device->clear_alarm(handler); });
  if (auto r = stylus.retrace(); !r) warn(r.error().message);
  else if (auto up = stylus.rise(config_.machine.clearance_z); !up) warn(up.error().message);
}

std::optional<Trace> ScanSession::next_trace(Run& run) {
  while (true) {
    if (!checkpoint()) return std::nullopt;
    auto next = run.trace->next(std::chrono::milliseconds(100));
    if (auto* t = std::get_if<Trace>(&next)) return std::move(*t);
    if (auto* e = std::get_if<drivers::Error>(&next)) {
      if (!fault(run, *e)) return std::nullopt;
      run.trace->start();
    }
  }
}

bool ScanSession::take_trace(Run& run, Level& level, const Trace& trace, double tolerance) {
  std::size_t off_plane = 0;
  std::vector<journal::Record> records;
  records.reserve(trace.points.size());
  auto sequence = static_cast<std::uint32_t>(level.hits.size());
  for (const auto& p : trace.points) {
    if (std::abs(run.frame.level_of(p) - level.z) > tolerance) {
      ++off_plane;
      continue;
    }
    records.push_back(journal::Hit{level.id, sequence++, p, {0, 0, 0}});
  }
  // One trace's points are journaled together, before any is used.
  if (auto r = run.journal->append(std::span<const journal::Record>(records)); !r) {
    set_state(ScanState::fault, r.error().message);
    return false;
  }
  for (const auto& record : records) level.hits.push_back(std::get<journal::Hit>(record));
  for (std::size_t i = 0; i < trace.points.size(); ++i) parts_.record->count_probe(true);
  if (!trace.points.empty()) {
    const auto& last = trace.points.back();  // where the operator's stylus was last
    parts_.record->set_stylus({last.x, last.y, last.z});
  }
  if (off_plane > 0) {
    char text[256];
    std::snprintf(text, sizeof text, "level z=%.3f: %zu traced point(s) more than %.2f mm off the plane: ignored",
                  level.z, off_plane, tolerance);
    parts_.record->warning(text);
  }
  return true;
}

bool ScanSession::trace_level(Run& run, Level& level, std::uint64_t finished_hits) {
  // The operator holds the stylus on the level plane by hand: points within
  // a quarter of the level spacing (of this refinement depth) belong to it.
  const double spacing = run.planned.size() >= 2 ? std::abs(run.planned[1] - run.planned[0])
                                                 : config_.scan.spacing.value_or(config_.scan.point_spacing);
  const double tolerance = 0.25 * spacing / std::pow(2.0, level.depth);
  const auto options = assembly_options(config_);
  TraceCoverage coverage(level.z, config_.scan.point_spacing, config_.scan.gap_factor);
  if (!run.trace) {
    run.trace = std::make_unique<TraceStream>(parts_.device);
    run.trace->start();
  }
  if (parts_.log) parts_.log->info("level z={:.3f}: trace it now (points within {:.2f} mm of the plane)", level.z, tolerance);
  char text[256];
  while (auto request = coverage.next()) {
    if (request->attempt > 1) {
      const auto longest = std::max_element(request->thin.begin(), request->thin.end(),
                                            [](const ThinSpan& a, const ThinSpan& b) { return a.length < b.length; });
      std::snprintf(text, sizeof text,
                    "level z=%.3f: %zu thin span(s), the longest %.1f mm from (%.1f, %.1f) to (%.1f, %.1f): trace "
                    "them again (attempt %d)",
                    level.z, request->thin.size(), longest->length, longest->from.x, longest->from.y, longest->to.x,
                    longest->to.y, request->attempt);
      parts_.record->warning(text);
    }
    std::optional<Trace> trace = next_trace(run);
    if (!trace) return false;
    if (trace->points.empty()) {  // "end of level" alone: nothing to trace here
      if (parts_.log) parts_.log->info("level z={:.3f}: the operator reports nothing to trace", level.z);
      break;
    }
    std::vector<double> heights;
    for (const auto& p : trace->points) heights.push_back(run.frame.level_of(p));
    std::nth_element(heights.begin(), heights.begin() + heights.size() / 2, heights.end());
    const double traced_z = heights[heights.size() / 2];
    if (std::abs(traced_z - level.z) > tolerance) {
      if (traced_z > level.z) {
        // The operator has moved on to a later level: keep that trace for it
        // and take this one as it is.
        run.trace->put_back(std::move(*trace));
        if (parts_.log) parts_.log->info("level z={:.3f}: the operator moved on to z={:.3f}", level.z, traced_z);
        break;
      }
      std::snprintf(text, sizeof text, "a trace at z=%.3f (%zu points) matches no level being scanned: ignored",
                    traced_z, trace->points.size());
      parts_.record->warning(text);
      continue;
    }
    if (!take_trace(run, level, *trace, tolerance)) return false;
    parts_.record->set_hits(finished_hits + level.hits.size());
    std::vector<LevelHit> hits;
    for (const auto& h : level.hits) hits.push_back({h.position, h.direction});
    coverage.traced(assemble_level(hits, level.z, run.frame, options));
  }
  if (!coverage.accepted() && !level.hits.empty()) {
    std::snprintf(text, sizeof text, "level z=%.3f: still thin after the operator's traces; it is used as it is", level.z);
    parts_.record->warning(text);
  }
  return true;
}

std::optional<std::string> ScanSession::resume_from_journal() {
  {
    std::lock_guard lock(mutex_);
    if (busy_) return std::nullopt;
  }
  // The newest scan folder whose journal has no ScanEnd is unfinished.
  std::error_code ec;
  std::vector<std::filesystem::path> candidates;
  for (const auto& entry : std::filesystem::directory_iterator(config_.daemon.state_dir, ec))
    if (entry.is_directory() && std::filesystem::exists(entry.path() / k_journal_name)) candidates.push_back(entry.path());
  std::sort(candidates.begin(), candidates.end());
  for (auto dir = candidates.rbegin(); dir != candidates.rend(); ++dir) {
    auto scanned = read_journal(*dir / k_journal_name);
    if (!scanned) {
      if (parts_.log) parts_.log->warn("cannot read {}: {}", (*dir / k_journal_name).string(), scanned.error().message);
      continue;
    }
    const auto& records = scanned->records;
    if (records.empty() || !std::holds_alternative<journal::ScanStart>(records.front())) continue;
    if (std::holds_alternative<journal::ScanEnd>(records.back())) return std::nullopt;  // newest scan is finished

    // The scan goes on with the settings it began with.
    Config settings = config_;
    try {
      const auto restore = restore_scan_settings(std::get<journal::ScanStart>(records.front()).plan, settings);
      if (!restore.resumable) {
        std::string why;
        for (const auto& r : restore.refused) why += (why.empty() ? "" : "; ") + r;
        const std::string text = "scan " + dir->filename().string() + " is unfinished but cannot resume: " + why +
                                 ": its hits would not match new ones. Its journal stays in " + dir->string() +
                                 "; restore the old setting to finish it";
        if (parts_.log) parts_.log->error("{}", text);
        parts_.record->warning(text);
        return std::nullopt;
      }
      for (const auto& r : restore.restored)
        if (parts_.log) parts_.log->info("resuming {} with its own {}", dir->filename().string(), r);
    } catch (const std::exception& e) {
      if (parts_.log)
        parts_.log->warn("scan {}: cannot read its journaled settings ({}): resuming with the config's",
                         dir->filename().string(), e.what());
      settings = config_;
    }
    adopt_settings(settings);

    Replay replay;
    auto journal = Journal::open(*dir / k_journal_name, replay, parts_.log);
    if (!journal) {
      if (parts_.log) parts_.log->error("cannot reopen {}: {}", dir->string(), journal.error().message);
      return std::nullopt;
    }
    auto run = std::make_unique<Run>();
    run->id = dir->filename().string();
    run->dir = *dir;
    run->journal = std::move(journal).value();
    const auto& start = std::get<journal::ScanStart>(replay.records.front());
    run->planned = start.levels;
    run->frame = make_plane_frame(config_.scan.normal).value_or(PlaneFrame{});
    parts_.record->begin_scan(run->id, static_cast<int>(run->planned.size()));

    // Completed levels go back into the skin in the order they were
    // finished, which is the order the uninterrupted scan used.
    std::map<std::uint32_t, Level> open_levels;
    std::map<std::uint32_t, std::pair<int, bool>> refinements;  // id -> depth, refined
    std::size_t replayed_hits = 0;
    constexpr std::uint32_t k_none = UINT32_MAX;
    std::uint32_t unfinished = k_none;  // id of a level started but not ended
    for (const auto& record : replay.records) {
      if (const auto* r = std::get_if<journal::Refinement>(&record)) {
        refinements[r->level] = {static_cast<int>(r->depth), true};
        run->next_refined_id = std::max<std::uint32_t>(run->next_refined_id,
                                                       r->level + 1 - static_cast<std::uint32_t>(run->planned.size()));
      } else if (const auto* r = std::get_if<journal::LevelStart>(&record)) {
        Level level{r->level, r->z, 0, false, {}};
        if (auto f = refinements.find(r->level); f != refinements.end()) std::tie(level.depth, level.refined) = f->second;
        open_levels[r->level] = level;
        unfinished = r->level;
      } else if (const auto* r = std::get_if<journal::Hit>(&record)) {
        if (auto level = open_levels.find(r->level); level != open_levels.end()) level->second.hits.push_back(*r);
      } else if (const auto* r = std::get_if<journal::LevelEnd>(&record)) {
        auto level = open_levels.find(r->level);
        if (level == open_levels.end()) continue;
        // A level refused before the restart is refused again (assembly and
        // the skin are deterministic) and, as in the scan that refused it,
        // not probed again.
        std::string error;
        const double z = level->second.z;
        if (auto raw = parts_.assembler(z, level->second.hits, error)) {
          if (auto added = run->skin.add_level(*raw)) {
            replayed_hits += level->second.hits.size();
            run->done[z] = done_level(level->second.hits);
            parts_.record->level_done(*raw, run->skin, level->second.refined);
          } else {
            parts_.record->level_refused(z, "refused by the skin: " + added.error->message);
            run->refused.insert(z);
          }
        } else {
          parts_.record->level_refused(z, error);
          run->refused.insert(z);
        }
        open_levels.erase(level);
        if (unfinished == r->level) unfinished = k_none;
      }
    }
    parts_.record->set_hits(replayed_hits);
    if (parts_.log)
      parts_.log->info("resuming {}: {} levels from the journal ({} hits, {} bytes of torn tail dropped)", run->id,
                       run->done.size(), replayed_hits, replay.truncated_bytes);
    (void)run->journal->append(journal::Resume{unfinished == k_none ? 0 : unfinished});
    const std::string id = run->id;
    launch(std::move(run));
    return id;
  }
  return std::nullopt;
}

namespace {

/// The in-process machine's own clock, s: it runs `sim.time_scale` times
/// faster than real time, or does not wait at all.
std::optional<double> sim_clock_s(const std::shared_ptr<drivers::Device>& device) {
  auto sim = std::dynamic_pointer_cast<sim::SimDevice>(device);
  if (!sim) return std::nullopt;
  auto t = drivers::wait<double>([&](auto handler) { sim->machine_time(handler); });
  if (!t) return std::nullopt;
  return *t;
}

}  // namespace

double ScanSession::machine_elapsed_s(const Run& run) const {
  if (run.sim_started_s) {
    if (auto now = sim_clock_s(parts_.device)) return *now - *run.sim_started_s;
  }
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - run.started).count();
}

void ScanSession::run_scan(Run& run) {
  run.sim_started_s = sim_clock_s(parts_.device);
  auto& log = parts_.log;
  bool planned_abort = false;  // aborted before the first level
  if (config_.machine.home_on_start && config_.machine.kind != drivers::MachineKind::arm) {
    set_state(ScanState::homing);
    while (true) {
      auto homed = drivers::wait<drivers::Vec3>([&](auto handler) { parts_.device->home(handler); });
      if (homed) {
        parts_.record->set_stylus({homed->x, homed->y, homed->z});
        break;
      }
      if (!fault(run, homed.error())) break;
    }
  }
  if (!checkpoint()) planned_abort = true;
  if (!planned_abort) set_state(ScanState::scanning);

  auto add_to_skin = [&](Level& level) -> bool {
    std::string error;
    auto raw = parts_.assembler(level.z, level.hits, error);
    if (!raw) {
      if (log) log->warn("level z={:.4f}: not assembled: {}", level.z, error);
      parts_.record->level_refused(level.z, error);
      run.refused.insert(level.z);
      return false;
    }
    if (auto status = run.skin.add_level(*raw); !status) {
      if (log) log->warn("level z={:.4f}: refused by the skin: {}", level.z, status.error->message);
      parts_.record->level_refused(level.z, "refused by the skin: " + status.error->message);
      run.refused.insert(level.z);
      return false;
    }
    run.done[level.z] = done_level(level.hits);
    parts_.record->level_done(*raw, run.skin, level.refined);
    return true;
  };
  // The fsync a level end owes, once its mesh revision is out and before
  // the stylus moves on; a failure is a journal fault like any other.
  auto settle_journal = [&]() -> bool {
    if (auto r = run.journal->settle(); !r) {
      set_state(ScanState::fault, r.error().message);
      return false;
    }
    return true;
  };

  // Refines the slab below `upper_z` while the reconstruction flags it and
  // the depth allows; depth-first so each new level is probed at once.
  std::function<bool(double, double, int)> refine = [&](double lower_z, double upper_z, int depth) -> bool {
    if (!config_.scan.adaptive || depth >= config_.scan.max_refine_depth) return true;
    const auto* slab = run.skin.slab_report(lower_z);
    if (!slab) return true;
    if (slab->upper_z != upper_z) {
      // Levels already lie between (replayed from the journal): refine each part.
      std::vector<double> between{lower_z};
      for (auto it = run.done.upper_bound(lower_z); it != run.done.end() && it->first < upper_z; ++it)
        between.push_back(it->first);
      between.push_back(upper_z);
      for (std::size_t k = 0; k + 1 < between.size(); ++k)
        if (!refine(between[k], between[k + 1], depth + 1)) return false;
      return true;
    }
    // Ambiguous (an n:m transition) or not Morse-simple (several critical
    // points, or a tube that closes over a slot): either asks for a level.
    const auto asks = std::find_if(slab->warnings.begin(), slab->warnings.end(), [](const reconstruct::Warning& w) {
      return w.action == reconstruct::SuggestedAction::kInsertLevel;
    });
    if (!slab->ambiguous && asks == slab->warnings.end()) return true;
    const double mid = 0.5 * (lower_z + upper_z);
    if (run.refused.count(mid)) return true;  // probed and refused before a restart, as it would be again
    const std::string reason = slab->ambiguous ? "slab " + std::to_string(lower_z) + ".." + std::to_string(upper_z) +
                                                     " is ambiguous"
                                               : asks->message;
    Level level{static_cast<std::uint32_t>(run.planned.size()) + run.next_refined_id++, mid, depth + 1, true, {}};
    (void)run.journal->append(journal::Refinement{level.id, mid, 0, 0, static_cast<std::uint32_t>(depth + 1), reason});
    parts_.record->refine(lower_z, upper_z, mid, reason);
    if (log) log->info("refining: {} (level z={:.3f}, depth {})", reason, mid, depth + 1);
    if (!scan_level(run, level)) return false;
    const bool added = add_to_skin(level);
    if (!settle_journal()) return false;
    if (added) {
      if (!refine(lower_z, mid, depth + 1)) return false;
      if (!refine(mid, upper_z, depth + 1)) return false;
    }
    return true;
  };

  std::optional<double> previous;
  for (std::size_t i = 0; !planned_abort && i < run.planned.size(); ++i) {
    const double z = run.planned[i];
    if (run.refused.count(z)) continue;  // replayed: the uninterrupted scan went on without it too
    if (run.done.count(z)) {  // replayed from the journal; its refinements may be unfinished
      if (previous && !refine(*previous, z, 0)) break;
      previous = z;
      continue;
    }
    Level level{static_cast<std::uint32_t>(i), z, 0, false, {}};
    if (!scan_level(run, level)) break;
    if (log) log->info("level {}/{} z={:.3f}: {} hits", i + 1, run.planned.size(), z, level.hits.size());
    const bool added = add_to_skin(level);
    if (!settle_journal()) break;
    if (!added) continue;
    if (previous && !refine(*previous, z, 0)) break;
    previous = z;
    const double elapsed = machine_elapsed_s(run);
    parts_.record->set_machine_time(elapsed, elapsed / static_cast<double>(i + 1) * static_cast<double>(run.planned.size() - i - 1));
  }

  bool aborted = false, shutting_down = false;
  {
    std::lock_guard lock(mutex_);
    aborted = abort_requested_;
    shutting_down = shutting_down_;
  }
  if (shutting_down) {  // no ScanEnd: the next start resumes this scan
    (void)run.journal->sync();
    if (log) log->info("scan {} interrupted; the journal is flushed and the scan resumes on the next start", run.id);
    return;
  }
  if (aborted) {
    (void)run.journal->append(journal::ScanEnd{journal::ScanEnd::Outcome::aborted, "aborted by the operator"});
    set_state(ScanState::aborted, "aborted by the operator");
    return;
  }
  if (state() == ScanState::fault) {
    (void)run.journal->append(journal::ScanEnd{journal::ScanEnd::Outcome::fault, "journal failure"});
    return;
  }
  if (auto finished = run.skin.finish(); !finished) {
    const std::string reason = "the skin could not be closed: " + finished.error->message;
    (void)run.journal->append(journal::ScanEnd{journal::ScanEnd::Outcome::fault, reason});
    set_state(ScanState::fault, reason);
    return;
  }
  parts_.record->set_machine_time(machine_elapsed_s(run), 0.0);
  parts_.record->skin_finished(run.skin);
  // Done before the results are written, so report.json says so; the
  // journal's ScanEnd comes after them (a kill in between redoes the finish).
  set_state(ScanState::done);
  std::vector<std::filesystem::path> result_dirs{run.dir};
  {
    std::lock_guard lock(mutex_);
    if (results_dir_) result_dirs.push_back(*results_dir_);
  }
  for (const auto& dir : result_dirs) {
    if (auto error = write_results(*parts_.record, dir)) {
      // No ScanEnd: the scan stays unfinished and the next start writes again.
      const std::string reason = "cannot write the results to " + dir.string() + ": " + *error;
      if (log) log->error("{}", reason);
      (void)run.journal->sync();
      set_state(ScanState::fault, reason);
      return;
    }
    if (log) log->info("wrote {} and {}", (dir / "mesh.ply").string(), (dir / "report.json").string());
  }
  (void)run.journal->append(journal::ScanEnd{journal::ScanEnd::Outcome::done, ""});
}

}  // namespace lamina::daemon
