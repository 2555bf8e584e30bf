#pragma once
// ScanSession: runs one scan at a time on its own thread, through any Device.
//
//   home ─► for each planned level (bottom up):
//             walker proposes probe moves ─► device ─► hit ─► journal (before use)
//             hits ─► level assembly ─► Skin::add_level ─► ScanRecord (new mesh revision)
//             slab ambiguous? ─► insert a level midway (up to max_refine_depth)
//           ─► Skin::finish ─► done
//
// Commands from the API (start, pause, resume, abort, home, stop) only set
// flags or start the thread: they never wait for motion. A device fault stops
// the scan in state `fault` with every hit kept; `resume` clears the alarm and
// re-probes the unfinished level. After a crash, a new session replays the
// journal and re-probes only the unfinished level.
//
// Its code is split by job (daemon/scan_session_internal.hpp lists the
// files): commands and faults, the run loop, the table walk, the arm trace,
// and journal replay.

#include <condition_variable>
#include <filesystem>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "daemon/config.hpp"
#include "daemon/journal.hpp"
#include "daemon/planner.hpp"
#include "daemon/scan_record.hpp"
#include "daemon/service.hpp"
#include "daemon/stylus_motion.hpp"
#include "daemon/trace_stream.hpp"
#include "drivers/device.hpp"
#include "reconstruct/contour_set.hpp"

namespace spdlog {
class logger;
}

namespace lamina::daemon {

/// A strategy's walk over one level (the planner's ContourFollower,
/// RadialSweep...): asks for probe moves until the level is covered.
class LevelWalker {
public:
  virtual ~LevelWalker() = default;
  /// The next probe move, or nullopt when the level is complete.
  virtual std::optional<ProbeMove> next() = 0;
  /// The outcome of the move next() asked for. True when a touch became a
  /// hit of the level (journaled, in the order the walker keeps them); a
  /// touch the walker has no use for (a seed line meeting a contour already
  /// followed, the touch that closes a contour) is false and stays out of
  /// the level's hits, so ordered assembly sees each contour once, in order.
  virtual bool report(const ProbeReport& outcome) = 0;
  /// After the last move: where to go, in order, so that the climb to the
  /// next level's clearance starts where it is free (empty: it already is).
  virtual std::vector<drivers::Vec3> leave() { return {}; }
};

/// Makes the walker of the level at `z`, given the accepted hits (ball
/// centres) of the level below it, if any (seeds for contours that cannot be
/// reached from outside).
using WalkerFactory =
    std::function<std::unique_ptr<LevelWalker>(double z, const std::vector<drivers::Vec3>& hits_below)>;

/// Turns the accepted hits of a level into its contours (stylus-compensated),
/// or an error message.
using LevelAssembler =
    std::function<std::optional<reconstruct::RawLevel>(double z, const std::vector<journal::Hit>& hits, std::string& error)>;

struct ScanSessionParts {
  std::shared_ptr<drivers::Device> device;
  /// Re-made from the scan's own settings when a scan starts or resumes
  /// (make_walker_factory, make_level_assembler).
  WalkerFactory walker;
  LevelAssembler assembler;
  std::shared_ptr<ScanRecord> record;
  std::shared_ptr<spdlog::logger> log;
};

class ScanSession final : public ScanControl {
public:
  ScanSession(Config config, ScanSessionParts parts);
  ~ScanSession() override;  ///< aborts a running scan and joins its thread

  protocol::Result<std::string> start(const std::optional<nlohmann::json>& plan) override;
  protocol::Result<void> pause() override;
  protocol::Result<void> resume() override;
  protocol::Result<void> abort() override;
  protocol::Result<void> home() override;
  protocol::Result<void> stop_machine() override;

  /// Looks for an unfinished scan in state_dir and continues it. Returns its
  /// id, or nullopt when there is nothing to resume.
  std::optional<std::string> resume_from_journal();
  /// Blocks until no scan runs; the final state.
  protocol::ScanState wait();
  /// SIGINT/SIGTERM: stop motion and the scan thread, flush the journal, and
  /// leave the scan unfinished so the next start resumes it.
  void shutdown();
  protocol::ScanState state() const;
  /// The finished (or partial) skin's folder: state_dir/<scan id>.
  std::filesystem::path scan_dir() const;
  /// A finished scan writes mesh.ply and report.json into its scan folder
  /// and, when set, into `dir` too (`--once --out DIR`), before its journal
  /// says it is finished: a kill at any moment leaves either an unfinished
  /// scan that the next start completes, or a finished one with its results.
  void set_results_dir(std::filesystem::path dir);
  /// How the level assembler is made from a scan's settings when it starts
  /// or resumes (default: make_level_assembler). Before start() or
  /// resume_from_journal() only; tests wrap the real one.
  using AssemblerFactory = std::function<LevelAssembler(const Config&)>;
  void set_assembler_factory(AssemblerFactory factory) { assembler_factory_ = std::move(factory); }

private:
  struct Level;
  struct Run;
  /// Claims the session for a new scan (start, resume): one claim at a time,
  /// so of N simultaneous starts exactly one wins. A scan that has ended but
  /// is still writing its results is waited for (milliseconds). The error
  /// when a scan runs or another claim holds the session.
  std::optional<protocol::ServiceError> claim();
  /// Gives a claim back that did not lead to a launch.
  void release_claim();
  /// resume_from_journal() once the session is claimed.
  std::optional<std::string> resume_claimed();
  /// Runs `run` on the scan thread; the claim becomes the running scan.
  void launch(std::unique_ptr<Run> run);
  void run_scan(Run& run);
  bool scan_level(Run& run, Level& level);
  bool walk_level(Run& run, Level& level, std::uint64_t finished_hits);   ///< tables: probe moves
  bool trace_level(Run& run, Level& level, std::uint64_t finished_hits);  ///< arms: the operator's traces
  /// The operator's next trace; nullopt when the scan stops instead.
  std::optional<Trace> next_trace(Run& run);
  /// Journals a trace's points that lie on the level's plane into `level`.
  bool take_trace(Run& run, Level& level, const Trace& trace, double tolerance);
  bool probe_once(Run& run, const ProbeMove& move, ProbeReport& report);
  /// Out of the part the way the walker came in, or back along the trail.
  void leave_level(Run& run, double z, const std::vector<drivers::Vec3>& way);
  StylusMotion& motion(Run& run);
  /// The [scan] and [probe] settings a scan runs with (a plan's, or those
  /// its journal began with); the walker and the assembler are re-made.
  void adopt_settings(const Config& config);
  bool checkpoint();
  /// A device error: journal it, set state `fault` with its reason, wait
  /// for the operator's resume (true: retry the operation) or abort (false).
  /// A device that is not open (it did not open at start-up) is opened
  /// first; the fault's reason is then why it will not open.
  bool fault(Run& run, const drivers::Error& error);
  /// Machine time since the run (re)started: the in-process machine's own
  /// clock, else wall time (a real machine's, or an arm operator's).
  double machine_elapsed_s(const Run& run) const;
  void set_state(protocol::ScanState state, const std::string& reason = {});

  Config config_;
  AssemblerFactory assembler_factory_;
  ScanSessionParts parts_;
  mutable std::mutex mutex_;
  std::condition_variable changed_;
  protocol::ScanState state_ = protocol::ScanState::idle;
  bool busy_ = false;      ///< a scan thread runs
  bool starting_ = false;  ///< a start (or resume) has claimed the session and is setting its scan up
  bool pause_requested_ = false;
  bool abort_requested_ = false;
  bool resume_requested_ = false;
  bool shutting_down_ = false;
  std::string scan_id_;
  std::optional<std::filesystem::path> results_dir_;
  std::thread worker_;
};

}  // namespace lamina::daemon
