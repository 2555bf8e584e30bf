// Tables: one level's probe moves, from the walker through StylusMotion to
// the journal; leaving the part the way the walker came in.
#include "daemon/scan_session_internal.hpp"

#include <cmath>
#include <cstdio>

#include <spdlog/logger.h>

#include "daemon/planner.hpp"
#include "drivers/sync.hpp"

namespace lamina::daemon {

using protocol::ScanState;

namespace {

drivers::Vec3 minus(const drivers::Vec3& a, const drivers::Vec3& b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
drivers::Vec3 plus_scaled(const drivers::Vec3& a, const drivers::Vec3& d, double s) {
  return {a.x + d.x * s, a.y + d.y * s, a.z + d.z * s};
}
drivers::Vec3 unit(const drivers::Vec3& v) {
  const double n = std::sqrt(v.x * v.x + v.y * v.y + v.z * v.z);
  return n > 0 ? drivers::Vec3{v.x / n, v.y / n, v.z / n} : drivers::Vec3{0, 0, 0};
}

}  // namespace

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

}  // namespace lamina::daemon
