#pragma once
// What the ScanSession's files share (not a public header: only
// daemon/scan_*.cpp include it). The session is split by job:
//   scan_session.cpp  commands from the API, the state machine, faults
//   scan_run.cpp      the run loop: levels bottom up, adaptive refinement, results
//   table_walk.cpp    tables: a level's probe moves through StylusMotion
//   arm_trace.cpp     arms: a level from the operator's traces
//   scan_replay.cpp   resume after a crash: the journal back into the skin

#include <chrono>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <map>
#include <memory>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include "daemon/journal.hpp"
#include "daemon/plane_frame.hpp"
#include "daemon/probing_stats.hpp"
#include "daemon/search_map.hpp"
#include "daemon/scan_session.hpp"
#include "daemon/stylus_motion.hpp"
#include "daemon/trace_stream.hpp"
#include "drivers/device.hpp"
#include "reconstruct/skin.hpp"

namespace lamina::daemon {

inline constexpr const char* k_journal_name = "journal.lj";

struct ScanSession::Level {
  std::uint32_t id = 0;
  double z = 0;
  int depth = 0;            ///< refinement depth: 0 for planned levels
  bool refined = false;
  std::vector<journal::Hit> hits;
  double machine_s = 0;     ///< what walking it cost (this process; 0 when replayed)
  double search_mm = 0;     ///< the length of its search lines
};

/// A level in the skin as later levels need it: its contours as the stylus
/// met them (ball centres: the next level's walk seeks them) and where its
/// walk ended. Not its journal records: a scan of 1,000 levels of 1,000 hits
/// would hold 56 MB of them.
struct DoneLevel {
  LevelPrediction prediction;
  std::size_t hits = 0;
  bool refined = false;
  double machine_s = 0;     ///< what walking it cost; 0: not known (replayed from the journal)
  double search_mm = 0;
  double contour_mm = 0;    ///< the length of its contours
};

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
  std::unique_ptr<MachineClock> clock;   ///< the machine's own clock, else the wall clock
  double clock_started_s = 0;            ///< `clock` when this process's run began
  ProbingStats probing;                  ///< the scan's: the journal's totals before this process plus its own
  double elapsed_before_s = 0;           ///< machine time of the scan's earlier processes (journal)
  std::size_t probes_since_snapshot = 0; ///< measuring probes since the last journaled Probing record
  double level_z = 0;                    ///< the level being probed (refusals are reported with it)
  SearchMap map;                         ///< tables: fences and free columns, for every level of the run
  bool survey_attempted = false;         ///< the fence survey ran (or was found not to apply)
  std::optional<double> estimate_s;      ///< the last estimate of the machine time to go...
  double estimate_at_s = 0;              ///< ...made at this machine time
  std::unique_ptr<TraceStream> trace;    ///< arms: the operator's traces
  std::unique_ptr<StylusMotion> motion;  ///< tables: where the stylus may go
};

}  // namespace lamina::daemon
