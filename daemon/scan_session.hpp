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
#include "daemon/level_walk.hpp"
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

/// A strategy's walk over one level (daemon/level_walk.hpp's LevelWalk, the
/// planner's RadialSweep): proposes steps (daemon/planner.hpp) until the
/// level is covered.
class LevelWalker {
public:
  virtual ~LevelWalker() = default;
  /// The next step, or nullopt when the level is complete.
  virtual std::optional<Step> next() = 0;
  /// The outcome of the step next() gave. True when a touch became a hit of
  /// the level (journaled, in the order the walker keeps them); a touch the
  /// walker has no use for (the touch that closes a contour) is false and
  /// stays out of the level's hits, so ordered assembly sees each contour
  /// once, in order.
  virtual bool report(const StepReport& outcome) = 0;
  /// How the level was searched (report.json levels[].search), if it says.
  virtual nlohmann::json search_report() const { return nullptr; }
};

/// Makes the walker of a level from what it starts with: its z, where the
/// stylus stands, the nearest finished levels' contours and the scan's
/// search map.
using WalkerFactory = std::function<std::unique_ptr<LevelWalker>(const WalkContext& context)>;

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

  /// A posted plan's fields replace the configured ones for this scan only.
  protocol::Result<std::string> start(const std::optional<protocol::PlanRequest>& plan) override;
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
  /// Runs one step of a walk on the machine. False when the scan stops
  /// (aborted, or a journal failure) instead.
  bool run_step(Run& run, const Step& step, StepReport& report);
  /// A refused or faulted step: the stylus back where it is known free
  /// (or the fault waits for the operator). False when the scan stops.
  bool recover(Run& run, const drivers::Error& error, std::size_t leg, StepReport& report);
  /// The fence survey (daemon/survey.hpp) once the part has been found on
  /// a level, before the next one. False when the scan stops.
  bool ensure_survey(Run& run);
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
  /// The scan's machine time: its earlier processes' (journal) plus this
  /// one's since the run began, on the machine's own clock when it keeps one
  /// (Device::machine_time), else the wall clock (a real machine's, or an
  /// arm operator's).
  double machine_elapsed_s(Run& run) const;
  /// The machine time still to go: the levels left, each costing what the
  /// levels so far cost per mm of contour (the survey's profile of the part
  /// says how long their contours will be) plus its search lines, and the
  /// inserted levels at the rate so far. Nullopt before a level is walked.
  std::optional<double> remaining_estimate(Run& run) const;
  /// The last estimate, less the machine time spent since (the status
  /// between levels).
  std::optional<double> live_remaining(Run& run) const;
  /// The probing figures (report.json and status `probing`) brought up to
  /// now and published with the estimate of the machine time still to go.
  void publish_probing(Run& run, std::optional<double> remaining_s);
  /// Journals the probing totals so far, so a resumed scan's figures add up.
  void journal_probing(Run& run);
  void set_state(protocol::ScanState state, const std::string& reason = {});

  const Config configured_;  ///< the config file's: each new scan starts from it
  Config config_;            ///< the running (or last) scan's: [scan] and [probe] as it applies them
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
