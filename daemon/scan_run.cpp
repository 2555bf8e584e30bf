// The run loop: home, the planned levels bottom up with adaptive refinement
// of the slabs the skin flags, then the finished skin and its results.
#include "daemon/scan_session_internal.hpp"

#include <algorithm>
#include <chrono>
#include <functional>

#include <spdlog/logger.h>

#include "daemon/scan_parts.hpp"
#include "drivers/sync.hpp"
#include "sim/sim_device.hpp"

namespace lamina::daemon {

using protocol::ScanState;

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
  // The figures so far ride with the level end, so a resume adds to them.
  const auto counts = parts_.record->probe_counts();
  (void)run.journal->append(journal::Probing{counts.probe_moves, counts.touches, machine_elapsed_s(run)});
  // The level's fsync waits until its mesh is published (settle_journal).
  (void)run.journal->append_sync_owed(journal::LevelEnd{level.id, static_cast<std::uint32_t>(level.hits.size())});
  return true;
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
    if (auto now = sim_clock_s(parts_.device)) return run.machine_time_before_s + (*now - *run.sim_started_s);
  }
  return run.machine_time_before_s + std::chrono::duration<double>(std::chrono::steady_clock::now() - run.started).count();
}

void ScanSession::run_scan(Run& run) {
  run.sim_started_s = sim_clock_s(parts_.device);
  auto& log = parts_.log;
  bool planned_abort = false;  // aborted before the first level
  const bool homes = config_.machine.home_on_start && config_.machine.kind != drivers::MachineKind::arm;
  set_state(homes ? ScanState::homing : ScanState::scanning);
  // A stop or an abort sent while the scan was being set up holds before the first motion.
  if (!checkpoint()) planned_abort = true;
  if (!planned_abort && homes) {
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
  if (!planned_abort && state() != ScanState::scanning) set_state(ScanState::scanning);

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
    // What was scanned, in the scan's folder (never in --out DIR: that is a
    // done scan's): the partial skin and its report.
    if (auto error = write_results(*parts_.record, run.dir)) {
      if (log) log->error("cannot write the aborted scan's results to {}: {}", run.dir.string(), *error);
    } else if (log) {
      log->info("wrote the aborted scan's {} and {}", (run.dir / "mesh.ply").string(), (run.dir / "report.json").string());
    }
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
