// The run loop: home, the planned levels bottom up with adaptive refinement
// of the slabs the skin flags, then the finished skin and its results.
#include "daemon/scan_session_internal.hpp"

#include <algorithm>
#include <chrono>
#include <functional>

#include <spdlog/logger.h>

#include "daemon/plane_geometry.hpp"
#include "daemon/scan_parts.hpp"
#include "drivers/sync.hpp"

namespace lamina::daemon {

using protocol::ScanState;

bool ScanSession::scan_level(Run& run, Level& level) {
  level.hits.clear();
  run.level_z = level.z;
  if (auto r = run.journal->append(journal::LevelStart{level.id, level.z}); !r) {
    set_state(ScanState::fault, r.error().message);
    return false;
  }
  parts_.record->level_started(level.z);
  // The scan's hits are those of its finished levels and of this one: a
  // level probed again (after a stop, a fault or a restart) counts once.
  std::uint64_t finished_hits = 0;
  for (const auto& [z, done] : run.done) finished_hits += done.hits;
  parts_.record->set_hits(finished_hits);
  const bool walked = config_.scan.strategy == ScanStrategy::trace ? trace_level(run, level, finished_hits)
                                                                   : walk_level(run, level, finished_hits);
  if (!walked) return false;
  journal_probing(run);
  // The level's fsync waits until its mesh is published (settle_journal).
  (void)run.journal->append_sync_owed(journal::LevelEnd{level.id, static_cast<std::uint32_t>(level.hits.size())});
  return true;
}

namespace {

double contour_length(const LevelPrediction& level) {
  double length = 0;
  for (const auto& c : level.contours) length += plane::perimeter(c.points);
  return length;
}

}  // namespace

std::optional<double> ScanSession::remaining_estimate(Run& run) const {
  // Levels still to probe: planned ones not done (nor refused).
  std::vector<double> left;
  for (double z : run.planned)
    if (!run.done.count(z) && !run.refused.count(z)) left.push_back(z);
  if (left.empty()) return 0.0;
  // What the levels walked in this process cost, against their contour
  // length and search lines.
  const double line_s_per_mm = 1.15 * 60.0 / config_.machine.travel_feed_mm_per_min;  // with the moves' ends
  const double spacing = config_.scan.min_feature + config_.probe.stylus_radius;
  struct Sample {
    double length, rest;
  };
  std::vector<Sample> samples;
  std::size_t planned_done = 0, refined_done = 0;
  double ray_length = 0, true_length = 0;
  for (const auto& [z, done] : run.done) {
    (done.refined ? refined_done : planned_done)++;
    if (done.machine_s <= 0) continue;
    samples.push_back({done.contour_mm, std::max(0.0, done.machine_s - done.search_mm * line_s_per_mm)});
    if (auto size = run.map.size_at(z); size && size->perimeter > 0) {
      ray_length += size->perimeter;
      true_length += done.contour_mm;
    }
  }
  if (samples.empty()) return std::nullopt;
  // rest = alpha * length + delta, least squares (alpha alone when the lengths do not vary).
  double sl = 0, sr = 0, sll = 0, slr = 0;
  for (const auto& s : samples) sl += s.length, sr += s.rest, sll += s.length * s.length, slr += s.length * s.rest;
  const double n = static_cast<double>(samples.size());
  double alpha = sl > 0 ? sr / sl : 0, delta = sl > 0 ? 0 : sr / n;
  const double det = n * sll - sl * sl;
  if (samples.size() >= 3 && det > 1e-6 * n * sll) {
    const double a = (n * slr - sl * sr) / det, d = (sr - a * sl) / n;
    if (a > 0 && d >= 0) alpha = a, delta = d;
  }
  // The contours still to come: the survey's profile of the part, scaled
  // to what the levels so far measured against it; else as the last level.
  const double scale = ray_length > 0 ? true_length / ray_length : 1.0;
  const double last_length = std::prev(run.done.end())->second.contour_mm;
  const double region_area = (config_.scan.region_max[0] - config_.scan.region_min[0]) *
                             (config_.scan.region_max[1] - config_.scan.region_min[1]);
  const double area = run.map.surveyed ? run.map.fenced_area() : region_area;
  double total = 0;
  for (double z : left) {
    const auto size = run.map.size_at(z);
    const double length = size ? scale * size->perimeter : last_length;
    const double section = size ? scale * scale * size->area : 0;
    const double search_mm = std::max(0.0, area - section) / spacing;
    total += alpha * length + delta + search_mm * line_s_per_mm;
  }
  // Levels the skin will ask for between them, at the rate it has so far.
  if (planned_done > 0) total *= 1.0 + static_cast<double>(refined_done) / static_cast<double>(planned_done);
  return total;
}

double ScanSession::machine_elapsed_s(Run& run) const {
  if (!run.clock) return run.elapsed_before_s;
  return run.elapsed_before_s + std::max(0.0, run.clock->now() - run.clock_started_s);
}

void ScanSession::publish_probing(Run& run, std::optional<double> remaining_s) {
  run.probing.elapsed_s = machine_elapsed_s(run);
  run.probing.settle_waits();
  const auto& p = config_.probe;
  parts_.record->set_probing(to_json(run.probing, p.approach, p.search, p.touch_feed_mm_per_min), run.probing.elapsed_s,
                             remaining_s);
}

std::optional<double> ScanSession::live_remaining(Run& run) const {
  if (!run.estimate_s) return std::nullopt;
  // Counting down from the last level's estimate, never to nothing while
  // levels are left (a level dearer than expected runs over it).
  const double spent = machine_elapsed_s(run) - run.estimate_at_s;
  return std::max(0.05 * *run.estimate_s, *run.estimate_s - spent);
}

void ScanSession::journal_probing(Run& run) {
  run.probing.elapsed_s = machine_elapsed_s(run);
  run.probing.settle_waits();
  run.probes_since_snapshot = 0;
  (void)run.journal->append(journal::Probing{run.probing});
}

void ScanSession::run_scan(Run& run) {
  run.clock = std::make_unique<MachineClock>(*parts_.device);
  run.clock_started_s = run.clock->now();
  auto& log = parts_.log;
  bool planned_abort = false;  // aborted before the first level
  const bool homes = config_.machine.home_on_start && config_.machine.kind != drivers::MachineKind::arm;
  set_state(homes ? ScanState::homing : ScanState::scanning);
  // A stop or an abort sent while the scan was being set up holds before the first motion.
  if (!checkpoint()) planned_abort = true;
  if (!planned_abort && homes) {
    while (true) {
      auto homed = motion(run).home();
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
    DoneLevel done{level_prediction(level.hits, level.z, config_), level.hits.size(), level.refined, level.machine_s,
                   level.search_mm, 0};
    done.contour_mm = contour_length(done.prediction);
    run.done[level.z] = std::move(done);
    // The machine time so far and the estimate of what is left go out
    // before level_done, so a client following the events (laminactl
    // watch) reads both with the level.
    auto remaining = remaining_estimate(run);
    if (!remaining) {
      std::size_t left = 0;
      for (const double z : run.planned) left += !run.done.count(z) && !run.refused.count(z);
      remaining = machine_elapsed_s(run) / static_cast<double>(run.done.size()) * static_cast<double>(left);
    }
    publish_probing(run, remaining);
    parts_.record->level_done(*raw, run.skin, level.refined, level.hits.size());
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
    auto remaining = remaining_estimate(run);
    if (!remaining) remaining = elapsed / static_cast<double>(i + 1) * static_cast<double>(run.planned.size() - i - 1);
    parts_.record->annotate_level(z, {{"elapsed_s", elapsed}, {"remaining_s", *remaining}});
    run.estimate_s = remaining;
    run.estimate_at_s = elapsed;
    publish_probing(run, remaining);
  }

  bool aborted = false, shutting_down = false;
  {
    std::lock_guard lock(mutex_);
    aborted = abort_requested_;
    shutting_down = shutting_down_;
  }
  if (shutting_down) {  // no ScanEnd: the next start resumes this scan
    journal_probing(run);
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
  publish_probing(run, 0.0);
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
