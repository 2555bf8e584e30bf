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
};

/// A level in the skin as later levels need it: where its hits touched
/// (the walker's seeds for the level above). Not its journal records: a
/// scan of 1,000 levels of 1,000 hits would hold 56 MB of them.
struct DoneLevel {
  std::vector<drivers::Vec3> hits;  ///< ball centres, machine mm
};

inline DoneLevel done_level(const std::vector<journal::Hit>& hits) {
  DoneLevel done;
  done.hits.reserve(hits.size());
  for (const auto& hit : hits) done.hits.push_back(hit.position);
  return done;
}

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
  double machine_time_before_s = 0;      ///< machine time the scan took before a restart (its journal's)
  std::unique_ptr<TraceStream> trace;    ///< arms: the operator's traces
  std::unique_ptr<StylusMotion> motion;  ///< tables: where the stylus may go
};

}  // namespace lamina::daemon
