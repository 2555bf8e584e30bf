// Resume after a crash: the newest unfinished scan's journal back into the
// skin, then the run goes on from its unfinished level.
#include "daemon/scan_session_internal.hpp"

#include <algorithm>
#include <map>
#include <tuple>
#include <variant>

#include <spdlog/logger.h>

#include "daemon/plane_geometry.hpp"
#include "daemon/scan_parts.hpp"
#include "daemon/scan_settings.hpp"

namespace lamina::daemon {

std::optional<std::string> ScanSession::resume_from_journal() {
  // The API serves while this runs: a start from a client must not race it.
  if (claim()) return std::nullopt;
  auto id = resume_claimed();
  if (!id) release_claim();
  return id;
}

std::optional<std::string> ScanSession::resume_claimed() {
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
    Config settings = configured_;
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
      settings = configured_;
    }
    adopt_settings(settings);

    Replay replay;
    auto journal = Journal::open(*dir / k_journal_name, replay, parts_.log);
    if (!journal) {
      if (parts_.log) parts_.log->error("cannot reopen {}: {}", dir->string(), journal.error().message);
      return std::nullopt;
    }
    auto run = std::make_unique<Run>();
    run->map = make_search_map(config_);
    run->id = dir->filename().string();
    run->dir = *dir;
    run->journal = std::move(journal).value();
    const auto& start = std::get<journal::ScanStart>(replay.records.front());
    run->planned = start.levels;
    run->frame = make_plane_frame(config_.scan.normal).value_or(PlaneFrame{});
    parts_.record->begin_scan(run->id, static_cast<int>(run->planned.size()), to_plan(config_.scan));

    // Completed levels go back into the skin in the order they were
    // finished, which is the order the uninterrupted scan used.
    std::map<std::uint32_t, Level> open_levels;
    std::map<std::uint32_t, std::pair<int, bool>> refinements;  // id -> depth, refined
    std::size_t replayed_hits = 0;
    constexpr std::uint32_t k_none = UINT32_MAX;
    std::uint32_t unfinished = k_none;  // id of a level started but not ended
    for (const auto& record : replay.records) {
      if (const auto* r = std::get_if<journal::Probing>(&record)) {
        // The newest totals count: the scan's machine time and probing so far.
        run->probing = r->stats;
        run->elapsed_before_s = r->stats.elapsed_s;
      } else if (const auto* r = std::get_if<journal::Refinement>(&record)) {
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
            DoneLevel done{level_prediction(level->second.hits, z, config_), level->second.hits.size(),
                           level->second.refined, 0, 0, 0};
            for (const auto& c : done.prediction.contours) done.contour_mm += plane::perimeter(c.points);
            run->done[z] = std::move(done);
            parts_.record->set_hits(replayed_hits);
            parts_.record->level_done(*raw, run->skin, level->second.refined, level->second.hits.size());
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

}  // namespace lamina::daemon
