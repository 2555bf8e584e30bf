// Tables: one level's walk, step by step, from the walker through StylusMotion
// to the journal; the fence survey once the part has been found.
#include "daemon/scan_session_internal.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <string>

#include <spdlog/logger.h>

#include "daemon/planner.hpp"
#include "daemon/survey.hpp"
#include "drivers/sync.hpp"

namespace lamina::daemon {

using protocol::ScanState;

namespace {

double distance(const drivers::Vec3& a, const drivers::Vec3& b) { return std::hypot(a.x - b.x, a.y - b.y, a.z - b.z); }

drivers::Vec3 toward(const drivers::Vec3& from, const drivers::Vec3& to, double mm) {
  const double d = distance(from, to);
  if (d <= 0) return from;
  const double t = std::min(1.0, mm / d);
  return {from.x + t * (to.x - from.x), from.y + t * (to.y - from.y), from.z + t * (to.z - from.z)};
}

}  // namespace

StylusMotion& ScanSession::motion(Run& run) {
  if (!run.motion) {
    if (!run.clock) run.clock = std::make_unique<MachineClock>(*parts_.device), run.clock_started_s = run.clock->now();
    run.motion = std::make_unique<StylusMotion>(*parts_.device, config_.machine.clearance_z,
                                                config_.machine.travel_feed_mm_per_min, run.clock.get(), &run.probing);
    run.motion->on_position([record = parts_.record](const drivers::Vec3& p) { record->set_stylus({p.x, p.y, p.z}); });
    run.motion->on_refusal([this, &run](const std::string& message) {
      if (parts_.log) parts_.log->warn("level {}: the machine refused a move: {}", run.level_z, message);
      parts_.record->refusal(run.level_z, message);
    });
  }
  return *run.motion;
}

bool ScanSession::recover(Run& run, const drivers::Error& error, std::size_t leg, StepReport& report) {
  auto& stylus = motion(run);
  report = StepReport{StepReport::Kind::refused, leg, {}, {}};
  // A command refused before it moved (a probe starting in contact, a target
  // outside the travel, a command rejected) leaves the stylus where it was.
  // An alarm does not (GRBL's hard limit: the position is lost until homed):
  // it is counted too, but stays a fault.
  const bool position_kept = is_refusal(error) && error.code != drivers::DeviceError::alarm;
  if (position_kept) {
    // Counted (StylusMotion) and warned. The machine did not move: clear its
    // alarm and take the stylus back to where it last stood free, so the
    // walk goes on from there (it skips or retries what was refused).
    (void)drivers::wait<void>([&](auto handler) { parts_.device->clear_alarm(handler); });
    stylus.forget_position();
    if (auto back = stylus.step_back(); back) {
      report.at = *back;
      return true;
    }
  }
  // A fault (or the way back failed): the operator sees to it; on resume
  // the position is the machine's, and the stylus rises to clearance by a
  // free way before the walk goes on. Where that fails, it stays a fault.
  drivers::Error current = error;
  while (true) {
    if (!fault(run, current)) return false;
    if (!checkpoint()) return false;
    stylus.forget();
    if (auto up = stylus.rise(config_.machine.clearance_z); !up) {
      current = up.error();
      continue;
    }
    auto at = stylus.position();
    if (!at) {
      current = at.error();
      continue;
    }
    report.at = *at;
    return true;
  }
}

bool ScanSession::run_step(Run& run, const Step& step, StepReport& report) {
  auto& stylus = motion(run);
  const double travel_feed = config_.machine.travel_feed_mm_per_min;
  for (std::size_t i = 0; i < step.travel.size(); ++i) {
    const Leg& leg = step.travel[i];
    switch (leg.kind) {
      case Leg::Kind::plain:
        if (auto r = stylus.move(leg.to); !r) return recover(run, r.error(), i, report);
        break;
      case Leg::Kind::guarded: {
        auto g = stylus.guarded(leg.to, travel_feed, leg.backoff);
        if (!g) return recover(run, g.error(), i, report);
        if (g->touched) {
          auto at = stylus.position();
          if (!at) return recover(run, at.error(), i, report);
          report = StepReport{StepReport::Kind::blocked, i, g->position, *at};
          return true;
        }
        break;
      }
      case Leg::Kind::escape:
        if (auto r = stylus.rise(config_.machine.clearance_z); !r) return recover(run, r.error(), i, report);
        break;
    }
  }
  auto at = stylus.position();
  if (!at) return recover(run, at.error(), step.travel.size(), report);
  if (!step.probe) {
    report = StepReport{StepReport::Kind::done, step.travel.size(), {}, *at};
    return true;
  }
  const drivers::Vec3 start = *at;
  auto probed = stylus.probe(*step.probe, config_.probe.touch_feed_mm_per_min);
  if (!probed) return recover(run, probed.error(), step.travel.size(), report);
  if (!probed->touched) {
    report = StepReport{StepReport::Kind::missed, step.travel.size(), {}, probed->position};
    return true;
  }
  // The floor counts probe.approach at the touch feed for each touch: what
  // this one travelled less than that is what the shorter approach saved.
  const double travelled = distance(start, probed->position);
  if (travelled < config_.probe.approach) {
    run.probing.approach_saved_s += (config_.probe.approach - travelled) * 60.0 / config_.probe.touch_feed_mm_per_min;
    ++run.probing.short_approaches;
  }
  // Off the surface back along the probe line (it was free), by the retract
  // distance at most, never behind where the probe began.
  const auto back = toward(probed->position, start, std::min(config_.probe.retract, travelled));
  if (auto r = stylus.move(back); !r) return recover(run, r.error(), step.travel.size(), report);
  report = StepReport{StepReport::Kind::touched, step.travel.size(), probed->position, back};
  return true;
}

bool ScanSession::ensure_survey(Run& run) {
  if (run.survey_attempted || config_.scan.strategy != ScanStrategy::contour_follow) return true;
  // Once a level has found the part: fences around what the lowest such
  // level found (the same level after a restart, so the same fences).
  const LevelPrediction* first = nullptr;
  for (const auto& [z, done] : run.done) {
    for (const auto& c : done.prediction.contours)
      if (!c.hole) first = &done.prediction;
    if (first) break;
  }
  if (!first || run.planned.empty()) return true;
  run.survey_attempted = true;
  std::vector<std::vector<Point2>> outlines;
  for (const auto& c : first->contours)
    if (!c.hole) outlines.push_back(c.points);
  const auto [low, high] = std::minmax_element(run.planned.begin(), run.planned.end());
  auto& stylus = motion(run);
  auto at = stylus.position();
  const WalkOptions options = WalkOptions::from(config_, run.frame);
  Survey survey(options, outlines, *low, *high, at ? *at : drivers::Vec3{0, 0, config_.machine.clearance_z}, run.map);
  const double started = machine_elapsed_s(run);
  run.level_z = first->z;
  while (auto step = survey.next()) {
    if (!checkpoint()) return false;
    StepReport report;
    if (!run_step(run, *step, report)) return false;
    survey.report(report);
  }
  auto summary = survey.summary();
  summary["machine_time_s"] = machine_elapsed_s(run) - started;
  if (parts_.log) {
    if (run.map.surveyed)
      parts_.log->info("survey: {} fence(s) certified at {} heights ({} loops, {} contacts, {:.0f} s)",
                       run.map.fences.size(), summary["heights"].get<std::size_t>(), summary["loops"].get<std::size_t>(),
                       summary["contacts"].get<std::size_t>(), summary["machine_time_s"].get<double>());
    else
      parts_.log->warn("survey failed ({}): every level searches the whole region",
                       summary["failed"].is_string() ? summary["failed"].get<std::string>() : "unknown");
  }
  if (!run.map.surveyed)
    parts_.record->warning("the fence survey failed (" +
                           (summary["failed"].is_string() ? summary["failed"].get<std::string>() : std::string("?")) +
                           "): every level searches the whole region");
  parts_.record->set_survey(std::move(summary));
  return true;
}

bool ScanSession::walk_level(Run& run, Level& level, std::uint64_t finished_hits) {
  if (!ensure_survey(run)) return false;
  while (true) {
    WalkContext context;
    context.z = level.z;
    auto at = motion(run).position();
    context.at = at ? *at : drivers::Vec3{0, 0, config_.machine.clearance_z};
    // The nearest finished levels: below first, then above (a level
    // inserted between two).
    if (auto it = run.done.lower_bound(level.z); it != run.done.begin()) context.nearby.push_back(std::prev(it)->second.prediction);
    if (auto it = run.done.upper_bound(level.z); it != run.done.end()) context.nearby.push_back(it->second.prediction);
    context.map = &run.map;
    auto walker = parts_.walker(context);
    std::uint32_t sequence = 0;
    std::size_t moved = 0, stuck = 0, steps = 0;
    std::map<std::string, double> by_purpose;  ///< machine time of this walk by what its steps were for
    const double started = machine_elapsed_s(run);
    const auto touches_before = run.probing.touches, misses_before = run.probing.misses;
    while (auto step = walker->next()) {
      if (!checkpoint()) return false;
      StepReport outcome;
      const double before = machine_elapsed_s(run);
      if (!run_step(run, *step, outcome)) return false;
      by_purpose[*step->purpose ? step->purpose : "other"] += machine_elapsed_s(run) - before;
      const bool touched = outcome.kind == StepReport::Kind::touched;
      (outcome.kind == StepReport::Kind::blocked || outcome.kind == StepReport::Kind::refused ? stuck : moved)++;
      if (parts_.log)
        parts_.log->trace("level {}: step of {} legs{}: {} leg {} at ({:.3f}, {:.3f}, {:.3f})", level.z,
                          step->travel.size(), step->probe ? " and a probe" : "",
                          touched                                        ? "touched"
                          : outcome.kind == StepReport::Kind::missed     ? "missed"
                          : outcome.kind == StepReport::Kind::blocked    ? "blocked"
                          : outcome.kind == StepReport::Kind::refused    ? "refused"
                                                                         : "done",
                          outcome.leg, outcome.contact.x, outcome.contact.y, outcome.contact.z);
      if (touched && ++run.probes_since_snapshot >= 256) journal_probing(run);
      if (++steps % 64 == 0) publish_probing(run, live_remaining(run));  // the status between levels
      if (!walker->report(outcome)) continue;
      const auto& d = step->direction;
      const drivers::Vec3 direction{d.x * run.frame.u.x + d.y * run.frame.v.x, d.x * run.frame.u.y + d.y * run.frame.v.y,
                                    d.x * run.frame.u.z + d.y * run.frame.v.z};
      journal::Hit hit{level.id, sequence++, outcome.contact, direction};
      if (auto r = run.journal->append(hit); !r) {  // journaled before it is used
        set_state(ScanState::fault, r.error().message);
        return false;
      }
      level.hits.push_back(hit);
      parts_.record->set_hits(finished_hits + level.hits.size());
    }
    level.machine_s = machine_elapsed_s(run) - started;
    auto search = walker->search_report();
    if (!search.is_null()) {
      if (search.contains("search_mm")) level.search_mm = search["search_mm"].get<double>();
      search["machine_time_s"] = level.machine_s;
      search["machine_s_by_purpose"] = by_purpose;
      search["touches"] = run.probing.touches - touches_before;
      search["misses"] = run.probing.misses - misses_before;
      parts_.record->level_search(level.z, std::move(search));
    }
    if (moved > 0 || stuck == 0) return true;
    // Not one step got anywhere: the stylus cannot get out to the part from
    // where it stands, or the search region lies inside the part. An empty
    // level here would be a lie (and every later level the same): stop
    // until the operator sees to it.
    auto status = drivers::wait<drivers::DeviceStatus>([&](auto handler) { parts_.device->query_status(handler); });
    char text[400];
    std::snprintf(text, sizeof text,
                  "level z=%.3f: all %zu steps were blocked before they got anywhere: the stylus "
                  "cannot get out to the part from (%.3f, %.3f, %.3f), or the search region lies inside the part; "
                  "move it clear or correct scan.region_min / region_max, and resume",
                  level.z, stuck, status ? status->position.x : NAN, status ? status->position.y : NAN,
                  status ? status->position.z : NAN);
    if (!fault(run, drivers::make_error(drivers::DeviceError::alarm, text))) return false;
    if (!checkpoint()) return false;
    motion(run).forget();  // the operator moved it
  }
}

}  // namespace lamina::daemon
