// The scan session end to end in one process: the in-process simulated
// machine probing a sphere, the radial walk, level assembly, the skin, the
// journal, and what the API would publish.
#include "daemon/scan_session.hpp"

#include <boost/asio/executor_work_guard.hpp>
#include <boost/asio/io_context.hpp>
#include <boost/asio/post.hpp>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <future>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <numbers>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "daemon/config.hpp"
#include "daemon/device_factory.hpp"
#include "daemon/journal.hpp"
#include "daemon/scan_parts.hpp"
#include "daemon/scan_record.hpp"
#include "drivers/envelope_guard.hpp"
#include "drivers/errors.hpp"
#include "drivers/sync.hpp"
#include "protocol/event_hub.hpp"
#include "reconstruct/mesh_check.hpp"
#include "sim/arm_emulator.hpp"
#include "sim/grbl_emulator.hpp"
#include "sim/part.hpp"
#include "sim/sim_device.hpp"

namespace lamina::daemon {
namespace {

using protocol::ScanState;

/// A plan as the API hands it over.
protocol::PlanRequest plan(nlohmann::json fields) { return {std::move(fields), {}}; }

constexpr double k_radius = 20;   // sphere:20 placed with its bottom at z = 0
constexpr double k_spacing = 4;   // mm between levels

/// The test scan: levels 2..38 every 4 mm over an 80 mm square region.
/// `machine`: the [machine] lines (and sub-tables) of the machine used;
/// `tail`: the tables after [scan].
std::string scan_config_text(const std::filesystem::path& state_dir, const std::string& machine,
                             const std::string& strategy, double point_spacing, const std::string& tail) {
  return R"([daemon]
listen = "127.0.0.1:0"
state_dir = ")" + state_dir.string() + R"("
[machine]
envelope_min = [0, 0, 0]
envelope_max = [300, 300, 200]
clearance_z = 150
)" + machine + R"([probe]
stylus_radius = 1.0
[scan]
z_min = 2.0
z_max = 38.0
spacing = 4.0
strategy = ")" + strategy + R"("
point_spacing = )" + std::to_string(point_spacing) + R"(
region_min = [110, 110]
region_max = [190, 190]
adaptive = false
)" + tail;
}

/// The in-process simulated table probing sphere:20.
std::string config_text(const std::filesystem::path& state_dir, double time_scale, const std::string& strategy) {
  return scan_config_text(state_dir, "driver = \"sim\"\ntimeout_s = 10\n", strategy, 3.0, R"([sim]
object = "sphere:20"
place = [150, 150, 0]
noise = 0.0
seed = 7
time_scale = )" + std::to_string(time_scale) + "\n");
}

/// The in-process machine, but its `nth` probe move (a measuring probe or a
/// guarded move) is answered with `code` without moving, the way a
/// controller refuses a probe that starts in contact.
class RefusesOneProbe final : public drivers::Device {
public:
  RefusesOneProbe(std::shared_ptr<drivers::Device> inner, boost::asio::any_io_executor executor, std::size_t nth,
                  drivers::DeviceError code)
      : inner_(std::move(inner)), executor_(std::move(executor)), nth_(nth), code_(code) {}

  drivers::DeviceInfo info() const override { return inner_->info(); }
  void open(drivers::Handler<void> done) override { inner_->open(std::move(done)); }
  void close() override { inner_->close(); }
  void home(drivers::Handler<drivers::Vec3> done) override { inner_->home(std::move(done)); }
  void move_to(drivers::Vec3 target, double feed, drivers::Handler<drivers::Vec3> done) override {
    inner_->move_to(target, feed, std::move(done));
  }
  void probe(drivers::Vec3 target, double feed, drivers::Handler<drivers::ProbeOutcome> done) override {
    if (++probes_ != nth_) return inner_->probe(target, feed, std::move(done));
    boost::asio::post(executor_, [done = std::move(done), code = code_] {
      done(drivers::make_error(code, "the probe move starts in contact with the part (refused by the test)"));
    });
  }
  void query_status(drivers::Handler<drivers::DeviceStatus> done) override { inner_->query_status(std::move(done)); }
  void stop() override { inner_->stop(); }
  void clear_alarm(drivers::Handler<void> done) override { inner_->clear_alarm(std::move(done)); }
  void start_stream(std::function<void(const drivers::ArmSample&)> on_sample, drivers::Handler<void> ended) override {
    inner_->start_stream(std::move(on_sample), std::move(ended));
  }
  void stop_stream() override { inner_->stop_stream(); }
  void machine_time(drivers::Handler<double> done) override { inner_->machine_time(std::move(done)); }

  std::size_t probes() const noexcept { return probes_; }

private:
  std::shared_ptr<drivers::Device> inner_;
  boost::asio::any_io_executor executor_;
  std::size_t nth_;
  drivers::DeviceError code_;
  std::atomic<std::size_t> probes_ = 0;
};

class ScanSessionTest : public ::testing::Test {
protected:
  void SetUp() override {
    dir_ = std::filesystem::temp_directory_path() /
           ("lamina-session-" + std::to_string(::getpid()) + "-" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    std::filesystem::remove_all(dir_);
    std::filesystem::create_directories(dir_);
    threads_.emplace_back([this] { io_.run(); });
  }
  void TearDown() override {
    session_.reset();
    if (device_) device_->close();
    work_.reset();
    io_.stop();
    for (auto& t : threads_) t.join();
    std::filesystem::remove_all(dir_);
  }

  /// time_scale 0: machine time does not wait at all.
  void build(double time_scale = 0, const std::string& strategy = "radial") {
    build_from(config_text(dir_ / "state", time_scale, strategy));
  }
  /// `open`: open the device as laminad does at start-up (false: leave it
  /// closed, as when it failed to open).
  void build_from(const std::string& text, bool open = true) {
    config_ = parse_config(text, dir_ / "lamina.toml");
    device_ = make_device(config_, io_.get_executor(), nullptr);
    if (open) {
      ASSERT_TRUE(drivers::wait<void>([&](auto h) { device_->open(h); }).ok());
    }
    record_ = std::make_shared<ScanRecord>(hub_);
    session_ = std::make_unique<ScanSession>(
        config_, ScanSessionParts{device_, make_walker_factory(config_), make_level_assembler(config_), record_, nullptr});
  }

  /// Lets `levels` levels land, then stops the way SIGTERM does; the scan
  /// must still be unfinished.
  void interrupt_after(int levels) {
    for (int i = 0; i < 4000 && record_->status().levels_done < levels; ++i)
      std::this_thread::sleep_for(std::chrono::milliseconds(2));
    session_->shutdown();
    ASSERT_GE(record_->status().levels_done, 1);
    ASSERT_LT(record_->status().levels_done, 10) << "the scan finished before it could be interrupted";
  }
  /// A new daemon on the same device: a fresh record and session with `config`
  /// (and its level assemblers made by `assemblers`, if given).
  void restart(const Config& config, ScanSession::AssemblerFactory assemblers = {}) {
    session_.reset();
    record_ = std::make_shared<ScanRecord>(hub_);
    session_ = std::make_unique<ScanSession>(
        config, ScanSessionParts{device_, make_walker_factory(config), make_level_assembler(config), record_, nullptr});
    if (assemblers) session_->set_assembler_factory(std::move(assemblers));
  }

  ScanState wait_for(std::initializer_list<ScanState> states) {
    for (int i = 0; i < 6000; ++i) {
      const auto s = session_->state();
      for (auto wanted : states)
        if (s == wanted) return s;
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    return session_->state();
  }

  /// The published mesh is a closed, manifold, outward skin free of
  /// self-intersections, in one piece, of this genus; returns its check.
  reconstruct::MeshCheck expect_closed_skin(long genus) {
    auto mesh = record_->mesh();
    if (!mesh) {
      ADD_FAILURE() << "no mesh published";
      return {};
    }
    const auto check = reconstruct::check_mesh(*mesh);
    EXPECT_TRUE(check.closed);
    EXPECT_TRUE(check.manifold);
    EXPECT_TRUE(check.outward);
    EXPECT_EQ(check.self_intersections, 0u);
    EXPECT_EQ(check.components, 1u);
    EXPECT_EQ(check.genus, genus);
    return check;
  }

  /// Largest distance of a mesh vertex from the true sphere.
  static double max_vertex_error(const reconstruct::TriangleMesh& mesh) {
    double worst = 0;
    for (const auto& v : mesh.vertices)
      worst = std::max(worst, std::abs(std::hypot(v.x - 150, v.y - 150, v.z - k_radius) - k_radius));
    return worst;
  }

  std::filesystem::path dir_;
  boost::asio::io_context io_;
  boost::asio::executor_work_guard<boost::asio::io_context::executor_type> work_ = boost::asio::make_work_guard(io_);
  std::vector<std::thread> threads_;
  std::shared_ptr<protocol::EventHub> hub_ = std::make_shared<protocol::EventHub>();
  Config config_;
  std::shared_ptr<drivers::Device> device_;
  std::shared_ptr<ScanRecord> record_;
  std::unique_ptr<ScanSession> session_;
};

class ScanSessionStrategyTest : public ScanSessionTest, public ::testing::WithParamInterface<const char*> {};

TEST_P(ScanSessionStrategyTest, ScansASphereIntoAClosedGenusZeroSkin) {
  build(0, GetParam());
  auto started = session_->start(std::nullopt);
  ASSERT_TRUE(started.ok()) << started.error().message;
  EXPECT_EQ(session_->wait(), ScanState::done)
      << record_->status().fault_reason << ::testing::PrintToString(record_->status().warnings);

  const auto status = record_->status();
  EXPECT_EQ(status.levels_done, 10);
  EXPECT_EQ(status.levels_planned, 10);
  EXPECT_GT(status.hits, 10u * 20u);
  // Every hit was a touch; some touches are not hits (a seed line meeting a
  // contour already followed), and some moves miss.
  const auto probing = record_->report()["probing"];
  EXPECT_GE(probing["touches"].get<std::uint64_t>(), status.hits);
  EXPECT_GE(probing["probe_moves"].get<std::uint64_t>(), probing["touches"].get<std::uint64_t>());
  // The in-process machine's own clock (time_scale 0: it does not wait),
  // not the few seconds of wall time the scan took.
  auto guard = std::dynamic_pointer_cast<drivers::EnvelopeGuard>(device_);
  ASSERT_TRUE(guard) << "make_device guards every driver";
  auto sim = std::dynamic_pointer_cast<sim::SimDevice>(guard->inner());
  ASSERT_TRUE(sim);
  auto machine_s = drivers::wait<double>([&](auto h) { sim->machine_time(h); });
  ASSERT_TRUE(machine_s);
  EXPECT_GT(*machine_s, 60.0);
  EXPECT_NEAR(probing["elapsed_s"].get<double>(), *machine_s, 1e-6 * *machine_s);
  EXPECT_NEAR(status.machine_time_s, *machine_s, 1e-6 * *machine_s);
  // The status shows the stylus where the machine has it.
  auto machine = drivers::wait<drivers::DeviceStatus>([&](auto h) { device_->query_status(h); });
  ASSERT_TRUE(machine);
  ASSERT_TRUE(status.device_position);
  const auto shown = *status.device_position;
  EXPECT_NEAR(shown[0], machine->position.x, 1e-9);
  EXPECT_NEAR(shown[1], machine->position.y, 1e-9);
  EXPECT_NEAR(shown[2], machine->position.z, 1e-9);
  auto mesh = record_->mesh();
  ASSERT_TRUE(mesh);
  const auto check = expect_closed_skin(0);
  // Every vertex within one level spacing of the true surface (the probed
  // contours themselves are within the stylus compensation's error).
  EXPECT_LT(max_vertex_error(*mesh), k_spacing);
  // The sphere between z = 2 and 38: its volume minus two caps of height 2.
  const double cap = std::numbers::pi * 4 * (3 * k_radius - 2) / 3;
  const double expected = 4.0 / 3.0 * std::numbers::pi * std::pow(k_radius, 3) - 2 * cap;
  EXPECT_NEAR(check.volume, expected, 0.05 * expected);

  // Every accepted hit is in the journal, framed and complete.
  auto journal = read_journal(session_->scan_dir() / "journal.lj");
  ASSERT_TRUE(journal.ok()) << journal.error().message;
  std::size_t hits = 0;
  for (const auto& r : journal->records) hits += std::holds_alternative<journal::Hit>(r);
  EXPECT_EQ(hits, status.hits);
  EXPECT_TRUE(std::holds_alternative<journal::ScanEnd>(journal->records.back()));
  EXPECT_EQ(journal->dropped_bytes, 0u);
}

INSTANTIATE_TEST_SUITE_P(Strategies, ScanSessionStrategyTest, ::testing::Values("radial", "contour-follow"));

TEST_F(ScanSessionTest, ContourFollowFindsTheHoleOfALyingTorusFromAbove) {
  // torus:30,10 lying on the table: every level is an annulus, and its hole
  // is open only from above. Genus 1 needs the hole on every level.
  std::string text = config_text(dir_ / "state", 0, "contour-follow");
  auto replace = [&text](const std::string& from, const std::string& to) {
    const auto at = text.find(from);
    ASSERT_NE(at, std::string::npos) << from;
    text.replace(at, from.size(), to);
  };
  replace("object = \"sphere:20\"", "object = \"torus:30,10\"");
  replace("z_min = 2.0\nz_max = 38.0\nspacing = 4.0", "z_min = 1.0\nz_max = 19.0\nspacing = 2.0");
  replace("region_min = [110, 110]\nregion_max = [190, 190]", "region_min = [100, 100]\nregion_max = [200, 200]");
  build_from(text);
  ASSERT_TRUE(session_->start(std::nullopt).ok());
  ASSERT_EQ(session_->wait(), ScanState::done)
      << record_->status().fault_reason << ::testing::PrintToString(record_->status().warnings);
  expect_closed_skin(1);
}

TEST_F(ScanSessionTest, ALevelWhereEveryProbeIsBlockedIsAFaultNotAnEmptyLevel) {
  // A box wider than the search region: every search line starts inside
  // it, so each guarded descent meets its top and no step gets anywhere.
  std::string text = config_text(dir_ / "state", 0, "contour-follow");
  const std::string from = "object = \"sphere:20\"";
  text.replace(text.find(from), from.size(), "object = \"box:120,120,40\"");
  build_from(text);
  ASSERT_TRUE(session_->start(std::nullopt).ok());
  EXPECT_EQ(wait_for({ScanState::fault, ScanState::done}), ScanState::fault);
  const auto status = record_->status();
  EXPECT_NE(status.fault_reason.find("level z=2.000: all"), std::string::npos) << status.fault_reason;
  EXPECT_NE(status.fault_reason.find("were blocked before they got anywhere"), std::string::npos) << status.fault_reason;
  EXPECT_EQ(status.levels_done, 0);
  ASSERT_TRUE(session_->abort().ok());
  EXPECT_EQ(session_->wait(), ScanState::aborted);
}

TEST_F(ScanSessionTest, ARefusedProbeIsCountedWarnedAndSkippedAndTheScanGoesOn) {
  // Issue 16: one refused probe (the machine did not move) is skipped from
  // where the stylus last stood free, with a warning, and counted in
  // report.json probing.refused_moves; the scan still comes out whole.
  build(0, "contour-follow");
  auto refusing = std::make_shared<RefusesOneProbe>(device_, io_.get_executor(), 200,
                                                    drivers::DeviceError::probe_in_contact);
  record_ = std::make_shared<ScanRecord>(hub_);
  session_ = std::make_unique<ScanSession>(
      config_, ScanSessionParts{refusing, make_walker_factory(config_), make_level_assembler(config_), record_, nullptr});
  ASSERT_TRUE(session_->start(std::nullopt).ok());
  ASSERT_EQ(session_->wait(), ScanState::done)
      << record_->status().fault_reason << ::testing::PrintToString(record_->status().warnings);
  ASSERT_GT(refusing->probes(), 200u);
  const auto probing = record_->report()["probing"];
  EXPECT_EQ(probing["refused_moves"].get<std::uint64_t>(), 1u) << probing.dump();
  bool warned = false;
  for (const auto& w : record_->status().warnings) warned |= w.find("the machine refused a move") != std::string::npos;
  EXPECT_TRUE(warned) << ::testing::PrintToString(record_->status().warnings);
  expect_closed_skin(0);
}

TEST_F(ScanSessionTest, AnAlarmOnAProbeIsCountedAndStaysAFault) {
  // An alarm loses the position (GRBL's hard limit): no skipping past it.
  build(0, "contour-follow");
  auto alarming = std::make_shared<RefusesOneProbe>(device_, io_.get_executor(), 200, drivers::DeviceError::alarm);
  record_ = std::make_shared<ScanRecord>(hub_);
  session_ = std::make_unique<ScanSession>(
      config_, ScanSessionParts{alarming, make_walker_factory(config_), make_level_assembler(config_), record_, nullptr});
  ASSERT_TRUE(session_->start(std::nullopt).ok());
  EXPECT_EQ(wait_for({ScanState::fault, ScanState::done}), ScanState::fault);
  EXPECT_NE(record_->status().fault_reason.find("refused by the test"), std::string::npos)
      << record_->status().fault_reason;
  ASSERT_TRUE(session_->abort().ok());
  EXPECT_EQ(session_->wait(), ScanState::aborted);
}

TEST_F(ScanSessionTest, RefusesASecondScanWhileOneRuns) {
  build();
  ASSERT_TRUE(session_->start(std::nullopt).ok());
  ASSERT_TRUE(session_->pause().ok());
  EXPECT_EQ(wait_for({ScanState::paused}), ScanState::paused);
  const auto second = session_->start(std::nullopt);
  ASSERT_FALSE(second.ok());
  EXPECT_EQ(second.error().kind, protocol::ServiceErrorKind::conflict);
  ASSERT_TRUE(session_->resume().ok());
  EXPECT_EQ(session_->wait(), ScanState::done);
}

// Two simultaneous starts from idle started two scans in 4 of 5 rounds (two
// folders, one caller stuck in join(), a scan that started by itself after
// the abort); eight ended the process. Of N starts released together exactly
// one wins and the others are refused as a conflict, each without waiting on
// the running scan.
TEST_F(ScanSessionTest, OfSimultaneousStartsExactlyOneWins) {
  build(2000);
  const auto state_dir = config_.daemon.state_dir;
  for (int round = 0; round < 4; ++round) {
    constexpr int k_starts = 8;
    std::atomic<int> ready{0};
    std::atomic<bool> go{false};
    std::vector<protocol::Result<std::string>> results(k_starts, protocol::ServiceError{});
    std::vector<double> seconds(k_starts, 0);
    std::vector<std::thread> starters;
    for (int i = 0; i < k_starts; ++i)
      starters.emplace_back([&, i] {
        ++ready;
        while (!go) std::this_thread::yield();
        const auto began = std::chrono::steady_clock::now();
        results[static_cast<std::size_t>(i)] = session_->start(std::nullopt);
        seconds[static_cast<std::size_t>(i)] =
            std::chrono::duration<double>(std::chrono::steady_clock::now() - began).count();
      });
    while (ready < k_starts) std::this_thread::yield();
    go = true;
    for (auto& t : starters) t.join();
    int won = 0, conflicts = 0;
    for (const auto& r : results) {
      won += r.ok();
      conflicts += !r.ok() && r.error().kind == protocol::ServiceErrorKind::conflict;
    }
    EXPECT_EQ(won, 1) << "round " << round;
    EXPECT_EQ(conflicts, k_starts - 1) << "round " << round;
    // A hang detector, not a speed target: the old code joined the running scan's thread.
    EXPECT_LT(*std::max_element(seconds.begin(), seconds.end()), 10.0) << "round " << round;
    ASSERT_TRUE(session_->abort().ok());
    EXPECT_EQ(session_->wait(), ScanState::aborted);
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
    EXPECT_EQ(session_->state(), ScanState::aborted) << "a scan started by itself after the abort, round " << round;
    std::size_t folders = 0;
    for (const auto& entry : std::filesystem::directory_iterator(state_dir)) folders += entry.is_directory();
    EXPECT_EQ(folders, static_cast<std::size_t>(round + 1)) << "scan folders after round " << round;
  }
}

TEST_F(ScanSessionTest, AbortKeepsWhatWasScanned) {
  build();
  ASSERT_TRUE(session_->start(std::nullopt).ok());
  ASSERT_TRUE(session_->pause().ok());
  EXPECT_EQ(wait_for({ScanState::paused}), ScanState::paused);
  ASSERT_TRUE(session_->abort().ok());
  EXPECT_EQ(session_->wait(), ScanState::aborted);
  auto journal = read_journal(session_->scan_dir() / "journal.lj");
  ASSERT_TRUE(journal.ok());
  const auto& end = std::get<journal::ScanEnd>(journal->records.back());
  EXPECT_EQ(end.outcome, journal::ScanEnd::Outcome::aborted);
}

TEST_F(ScanSessionTest, ResumesAnInterruptedScanFromItsJournal) {
  build(2000);  // slow enough (about 0.1 s a level) to be interrupted mid-scan
  ASSERT_TRUE(session_->start(std::nullopt).ok());
  ASSERT_NO_FATAL_FAILURE(interrupt_after(4));
  const auto before = record_->status();
  const auto dir = session_->scan_dir();

  restart(config_);  // a new daemon: same config, fresh record
  const auto resumed = session_->resume_from_journal();
  ASSERT_TRUE(resumed);
  EXPECT_EQ(*resumed, dir.filename().string());
  EXPECT_EQ(session_->wait(), ScanState::done);
  EXPECT_EQ(record_->status().levels_done, 10) << record_->levels().dump().substr(0, 0)
      << ::testing::PrintToString(record_->status().warnings) << " before: " << before.levels_done;
  EXPECT_GE(record_->status().hits, before.hits);  // the journaled hits were kept
  const auto check = reconstruct::check_mesh(*record_->mesh());
  EXPECT_TRUE(check.closed);
  EXPECT_EQ(check.genus, 0);
  // Nothing more to resume.
  EXPECT_FALSE(session_->resume_from_journal());
}

// A resumed scan's report.json counted only the last process's probing
// (12,468 s against 46,639 s uninterrupted). The same scan, once whole and
// once interrupted after 4 levels and resumed by a fresh record, probes the
// same moves: the level the interruption cut is probed again whole, and
// only what it had probed before the cut is not counted.
TEST_F(ScanSessionTest, ProbingFiguresAddUpAcrossAResume) {
  build(2000);
  ASSERT_TRUE(session_->start(std::nullopt).ok());
  ASSERT_EQ(session_->wait(), ScanState::done);
  const auto whole = record_->report()["probing"];
  ASSERT_GT(whole.value("probe_moves", 0), 0);

  config_.daemon.state_dir = dir_ / "state-resumed";
  restart(config_);
  ASSERT_TRUE(session_->start(std::nullopt).ok());
  ASSERT_NO_FATAL_FAILURE(interrupt_after(4));
  restart(config_);
  ASSERT_TRUE(session_->resume_from_journal());
  ASSERT_EQ(session_->wait(), ScanState::done);
  const auto resumed = record_->report()["probing"];
  EXPECT_EQ(resumed.value("probe_moves", 0), whole.value("probe_moves", 0)) << resumed.dump() << " vs " << whole.dump();
  EXPECT_EQ(resumed.value("touches", 0), whole.value("touches", 0));
  // Machine time: the same moves, and a homing more at the resume.
  EXPECT_GE(resumed.value("elapsed_s", 0.0), 0.99 * whole.value("elapsed_s", 0.0));
  EXPECT_LE(resumed.value("elapsed_s", 0.0), 1.5 * whole.value("elapsed_s", 0.0));
  EXPECT_DOUBLE_EQ(record_->status().machine_time_s, resumed.value("elapsed_s", 0.0));
}

/// Makes the configured assembler, but one to which level z = `z` cannot be assembled.
ScanSession::AssemblerFactory refusing_assembler(double z) {
  return [z](const Config& config) -> LevelAssembler {
    return [inner = make_level_assembler(config), z](double at, const std::vector<journal::Hit>& hits,
                                                      std::string& error) -> std::optional<reconstruct::RawLevel> {
      if (std::abs(at - z) < 1e-9) {
        error = "test: this level cannot be assembled";
        return std::nullopt;
      }
      return inner(at, hits, error);
    };
  };
}

TEST_F(ScanSessionTest, AResumedScanDoesNotProbeALevelRefusedBeforeTheRestart) {
  build(2000);
  // Uninterrupted: level z = 10 is probed, refused, and left out.
  restart(config_, refusing_assembler(10));
  ASSERT_TRUE(session_->start(std::nullopt).ok());
  ASSERT_EQ(session_->wait(), ScanState::done) << record_->status().fault_reason;
  const auto whole = *record_->mesh();
  const auto whole_report = record_->report();
  ASSERT_EQ(whole_report["refused_levels"].size(), 1u) << whole_report["refused_levels"].dump();
  EXPECT_EQ(record_->status().levels_done, 9);

  // Interrupted after z = 10 was refused, then resumed by a new daemon.
  restart(config_, refusing_assembler(10));
  ASSERT_TRUE(session_->start(std::nullopt).ok());
  ASSERT_NO_FATAL_FAILURE(interrupt_after(4));  // 2, 6, (10 refused), 14, 18...
  const auto dir = session_->scan_dir();
  restart(config_, refusing_assembler(10));
  ASSERT_TRUE(session_->resume_from_journal());
  ASSERT_EQ(session_->wait(), ScanState::done) << record_->status().fault_reason;
  EXPECT_EQ(record_->status().levels_done, 9);
  const auto report = record_->report();
  ASSERT_EQ(report["refused_levels"].size(), 1u) << report["refused_levels"].dump();
  EXPECT_NEAR(report["refused_levels"][0]["z"].get<double>(), 10.0, 1e-9);
  // Level 10 was probed once, before the restart, as in the uninterrupted scan.
  auto journal = read_journal(dir / "journal.lj");
  ASSERT_TRUE(journal.ok()) << journal.error().message;
  int starts_at_10 = 0;
  for (const auto& r : journal->records)
    if (const auto* start = std::get_if<journal::LevelStart>(&r)) starts_at_10 += std::abs(start->z - 10.0) < 1e-9;
  EXPECT_EQ(starts_at_10, 1);
  const auto resumed = *record_->mesh();
  // And the mesh is the uninterrupted scan's.
  ASSERT_EQ(resumed.vertices.size(), whole.vertices.size());
  EXPECT_EQ(resumed.triangles, whole.triangles);
  for (std::size_t i = 0; i < whole.vertices.size(); ++i) {
    const auto &a = resumed.vertices[i], &b = whole.vertices[i];
    ASSERT_TRUE(a.x == b.x && a.y == b.y && a.z == b.z) << "vertex " << i;
  }
}

TEST_F(ScanSessionTest, AResumedScanKeepsThePlanItWasStartedWith) {
  build(2000);
  // Through the API: points every 1.5 mm where the config says 3. Radial
  // rays on this region: 83 a level at 1.5 mm, 41 at 3.
  ASSERT_TRUE(session_->start(plan({{"point_spacing", 1.5}})).ok());
  ASSERT_NO_FATAL_FAILURE(interrupt_after(3));

  restart(config_);  // a new daemon with the same config file, which still says 3 mm
  ASSERT_TRUE(session_->resume_from_journal());
  EXPECT_EQ(session_->wait(), ScanState::done);
  const auto report = record_->report();
  ASSERT_EQ(report["levels"].size(), 10u);
  for (const auto& level : report["levels"])
    EXPECT_GT(level["points"].get<int>(), 70) << "level z=" << level["z"] << " was probed at 3 mm, not 1.5";
}

TEST_F(ScanSessionTest, AnotherStylusDoesNotResumeTheOldOnesScan) {
  build(2000);
  ASSERT_TRUE(session_->start(std::nullopt).ok());
  ASSERT_NO_FATAL_FAILURE(interrupt_after(2));
  const auto dir = session_->scan_dir();

  // The technician changed the stylus and the config while the daemon was down.
  Config other = config_;
  other.probe.stylus_radius = 1.5;
  restart(other);
  EXPECT_FALSE(session_->resume_from_journal());
  const auto warnings = ::testing::PrintToString(record_->status().warnings);
  EXPECT_NE(warnings.find("cannot resume: probe.stylus_radius was 1, is now 1.5"), std::string::npos) << warnings;
  // Its journal is kept as it was: still unfinished.
  auto journal = read_journal(dir / "journal.lj");
  ASSERT_TRUE(journal);
  ASSERT_FALSE(journal->records.empty());
  EXPECT_FALSE(std::holds_alternative<journal::ScanEnd>(journal->records.back()));
}

std::string file_bytes(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

TEST_F(ScanSessionTest, WritesTheResultsBeforeTheJournalSaysTheScanIsFinished) {
  build();
  const auto out = dir_ / "out";
  session_->set_results_dir(out);
  ASSERT_TRUE(session_->start(std::nullopt).ok());
  ASSERT_EQ(session_->wait(), ScanState::done);
  const auto dir = session_->scan_dir();
  const std::string mesh = file_bytes(out / "mesh.ply");
  ASSERT_FALSE(mesh.empty());
  EXPECT_EQ(file_bytes(dir / "mesh.ply"), mesh);
  EXPECT_FALSE(std::filesystem::exists(out / "mesh.tmp.ply"));
  // report.json: the reconstruction report in lamina-reconstruct's form
  // (reconstruct/report_json.hpp) with the scan's fields around it.
  const auto report = nlohmann::json::parse(file_bytes(out / "report.json"));
  EXPECT_EQ(report["state"], "done");
  EXPECT_GT(report["hits"].get<int>(), 0);
  ASSERT_FALSE(report["levels"].empty());
  for (const auto& level : report["levels"]) {
    EXPECT_TRUE(level["repairs"].is_number_unsigned()) << level.dump();
    EXPECT_TRUE(level["repair_details"].is_object() && level["repair_details"].contains("spikes")) << level.dump();
  }
  ASSERT_FALSE(report["slabs"].empty());
  for (std::size_t i = 0; i < report["slabs"].size(); ++i) EXPECT_EQ(report["slabs"][i]["index"].get<std::size_t>(), i);
  ASSERT_TRUE(report["ambiguous_slabs"].is_array());
  for (const auto& slab : report["ambiguous_slabs"]) {
    ASSERT_TRUE(slab.is_object()) << slab.dump();
    EXPECT_TRUE(report["slabs"].at(slab["index"].get<std::size_t>())["ambiguous"].get<bool>());
  }
  EXPECT_TRUE(report["topology"]["closed"].get<bool>());
  EXPECT_EQ(report["mesh"]["triangles"], report["triangles"]);

  // A kill while the ScanEnd record was being written: its torn tail is
  // dropped on restart, and the results are gone too (say the operator
  // cleared --out). The restart finishes the scan again, with the same mesh.
  // The session goes first: until it closes the journal, the file may still
  // end in the space reserved for more records, and cutting a byte there
  // would not touch the ScanEnd.
  session_.reset();
  const auto journal = dir / "journal.lj";
  std::filesystem::resize_file(journal, std::filesystem::file_size(journal) - 1);
  std::filesystem::remove(out / "mesh.ply");
  std::filesystem::remove(out / "report.json");
  record_ = std::make_shared<ScanRecord>(hub_);
  session_ = std::make_unique<ScanSession>(
      config_, ScanSessionParts{device_, make_walker_factory(config_), make_level_assembler(config_), record_, nullptr});
  session_->set_results_dir(out);
  const auto resumed = session_->resume_from_journal();
  ASSERT_TRUE(resumed);
  EXPECT_EQ(*resumed, dir.filename().string());
  EXPECT_EQ(session_->wait(), ScanState::done);
  EXPECT_EQ(file_bytes(out / "mesh.ply"), mesh);
  EXPECT_EQ(file_bytes(dir / "mesh.ply"), mesh);
  auto records = read_journal(journal);
  ASSERT_TRUE(records.ok());
  EXPECT_TRUE(std::holds_alternative<journal::ScanEnd>(records->records.back()));
  EXPECT_FALSE(session_->resume_from_journal());
}

/// An emulator served on its own thread until this is destroyed: declare it
/// after the machine and options it serves with, so it stops first.
class ServedEmulator {
public:
  /// Sets `options.on_ready`, runs `serve(options, stop)` on the thread and
  /// waits for the link to come up.
  template <class Options, class Serve>
  void start(Options& options, Serve serve, const char* what) {
    auto ready = std::make_shared<std::promise<void>>();
    auto up = ready->get_future();
    options.on_ready = [ready](const std::string&) { ready->set_value(); };
    thread_ = std::thread([this, &options, serve] { (void)serve(options, stop_); });
    if (up.wait_for(std::chrono::seconds(30)) != std::future_status::ready) ADD_FAILURE() << what << " did not come up";
  }
  ~ServedEmulator() {
    stop_ = true;
    if (thread_.joinable()) thread_.join();
  }

private:
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

/// lamina-sim's arm on a pty, in this process: the simulated operator traces
/// sphere:20 at z = from, from + step, ... <= to.
class ArmOperator {
public:
  /// `faults` start disabled: the test turns them on through `control`.
  ArmOperator(const std::filesystem::path& link, double from, double to, double step, const std::string& faults = {}) {
    control->faults_enabled = false;
    options_.faults = sim::parse_fault_spec(faults);
    options_.control = control;
    sim::PartOptions part;
    part.place = sim::Vec3{150, 150, 0};
    sim::MachineOptions machine;
    machine.require_homing = false;
    machine_ = std::make_unique<sim::Machine>(sim::Part::load("sphere:20", part), machine);
    options_.pty_link = link.string();
    options_.from_z_mm = from;
    options_.to_z_mm = to;
    options_.step_z_mm = step;
    // 500 lines a second: about what a 115200-baud line carries. Faster, a
    // loaded ASan reader falls behind and the emulator drops lines (a serial
    // arm cannot buffer), which is another test.
    options_.time_scale = 5;
    options_.hand_speed_mm_per_s = 100;
    options_.point_spacing_mm = 2.0;
    served_.start(
        options_, [this](auto& o, const auto& stop) { return sim::run_arm_emulator(*machine_, o, nullptr, stop); },
        "the arm emulator");
  }
  std::shared_ptr<sim::EmulatorControl> control = std::make_shared<sim::EmulatorControl>();

private:
  std::unique_ptr<sim::Machine> machine_;
  sim::ArmEmulatorOptions options_;
  ServedEmulator served_;
};

/// The arm on the emulator's pty, tracing by hand.
std::string arm_config_text(const std::filesystem::path& state_dir, const std::filesystem::path& link) {
  return scan_config_text(state_dir, "kind = \"arm\"\ndriver = \"arm\"\n[machine.serial]\ndevice = \"" + link.string() + "\"\n",
                          "trace", 2.0, "");
}

TEST_F(ScanSessionTest, TracesASphereWithTheArmIntoAClosedSkin) {
  const auto link = dir_ / "arm";
  ArmOperator arm(link, 2, 38, 4);  // the levels the daemon plans
  build_from(arm_config_text(dir_ / "state", link));
  ASSERT_TRUE(session_->start(std::nullopt).ok());
  ASSERT_EQ(session_->wait(), ScanState::done)
      << record_->status().fault_reason << ::testing::PrintToString(record_->status().warnings);
  const auto status = record_->status();
  EXPECT_EQ(status.levels_done, 10);
  EXPECT_TRUE(status.warnings.empty()) << ::testing::PrintToString(status.warnings);
  auto mesh = record_->mesh();
  ASSERT_TRUE(mesh);
  expect_closed_skin(0);
  // Hand jitter is 0.02 mm: the traced contours are on the sphere, so the
  // skin is within the chordal error of a 4 mm spacing.
  EXPECT_LT(max_vertex_error(*mesh), k_spacing);
  auto journal = read_journal(session_->scan_dir() / "journal.lj");
  ASSERT_TRUE(journal.ok()) << journal.error().message;
  std::size_t hits = 0;
  for (const auto& r : journal->records) hits += std::holds_alternative<journal::Hit>(r);
  EXPECT_EQ(hits, status.hits);
  EXPECT_GT(hits, 10u * 20u);
  // The stylus is shown where the operator's last traced point was.
  const journal::Hit* last = nullptr;
  for (const auto& r : journal->records)
    if (const auto* hit = std::get_if<journal::Hit>(&r)) last = hit;
  ASSERT_TRUE(last);
  ASSERT_TRUE(status.device_position);
  const auto shown = *status.device_position;
  EXPECT_DOUBLE_EQ(shown[0], last->position.x);
  EXPECT_DOUBLE_EQ(shown[1], last->position.y);
  EXPECT_DOUBLE_EQ(shown[2], last->position.z);
}

TEST_F(ScanSessionTest, AnArmOperatorWhoSkipsLevelsLeavesThemOutAndTheRestIsUsed) {
  // The daemon plans every 4 mm from z = 2; the operator traces every 8 mm
  // from z = 6. Each skipped level sees the next level's trace, keeps it for
  // that level and stays empty; the traced ones make a closed skin. (The
  // daemon waits for the operator: a planned level never traced waits until
  // the scan is aborted, so the operator here ends on the last planned level.)
  const auto link = dir_ / "arm";
  ArmOperator arm(link, 6, 38, 8);
  build_from(arm_config_text(dir_ / "state", link));
  ASSERT_TRUE(session_->start(std::nullopt).ok());
  ASSERT_EQ(session_->wait(), ScanState::done)
      << record_->status().fault_reason << ::testing::PrintToString(record_->status().warnings);
  const auto status = record_->status();
  EXPECT_EQ(status.levels_done, 5);  // z = 6, 14, 22, 30, 38
  const auto levels = record_->levels();
  ASSERT_EQ(levels.size(), 5u) << levels.dump();
  for (std::size_t i = 0; i < levels.size(); ++i) EXPECT_DOUBLE_EQ(levels[i]["z"].get<double>(), 6.0 + 8.0 * i);
  expect_closed_skin(0);
}

TEST_F(ScanSessionTest, AnArmDropoutIsAFaultAndTheScanGoesOnWhenTheOperatorResumes) {
  const auto link = dir_ / "arm";
  ArmOperator arm(link, 2, 38, 4, "silence-after=1");
  build_from(arm_config_text(dir_ / "state", link));
  ASSERT_TRUE(session_->start(std::nullopt).ok());
  for (int i = 0; i < 6000 && record_->status().levels_done < 3; ++i) std::this_thread::sleep_for(std::chrono::milliseconds(5));
  ASSERT_GE(record_->status().levels_done, 3);
  arm.control->faults_enabled = true;  // the arm goes quiet mid-scan
  ASSERT_EQ(wait_for({ScanState::fault, ScanState::done}), ScanState::fault);
  const auto faulted = record_->status();
  EXPECT_NE(faulted.fault_reason.find("dropout"), std::string::npos) << faulted.fault_reason;
  EXPECT_LT(faulted.levels_done, 10);
  arm.control->faults_enabled = false;  // the cable is back
  ASSERT_TRUE(session_->resume().ok());
  ASSERT_EQ(session_->wait(), ScanState::done)
      << record_->status().fault_reason << ::testing::PrintToString(record_->status().warnings);
  // No hit taken before the fault was lost, and the scan went on. The
  // simulated operator keeps tracing while the arm is silent and never
  // retraces: how many levels the silence costs depends on how fast the
  // dropout is seen (a loaded machine: several), so only what never
  // depends on it is checked: the levels kept and a closed, manifold skin.
  const auto after = record_->status();
  EXPECT_GE(after.hits, faulted.hits);
  EXPECT_GE(after.levels_done, faulted.levels_done) << ::testing::PrintToString(after.warnings);
  auto mesh = record_->mesh();
  ASSERT_TRUE(mesh);
  const auto check = reconstruct::check_mesh(*mesh);
  EXPECT_TRUE(check.closed);
  EXPECT_TRUE(check.manifold);
  EXPECT_EQ(check.self_intersections, 0u);
}

/// lamina-sim's GRBL table on a pty, in this process, probing sphere:20.
class GrblTable {
public:
  explicit GrblTable(const std::filesystem::path& link) {
    sim::PartOptions part;
    part.place = sim::Vec3{150, 150, 0};
    machine_ = std::make_unique<sim::Machine>(sim::Part::load("sphere:20", part), sim::MachineOptions{});
    options_.pty_link = link.string();
    options_.time_scale = 1000;
    served_.start(
        options_, [this](auto& o, const auto& stop) { return sim::run_grbl_emulator(*machine_, o, nullptr, stop); },
        "the GRBL emulator");
  }

private:
  std::unique_ptr<sim::Machine> machine_;
  sim::GrblEmulatorOptions options_;
  ServedEmulator served_;
};

TEST_F(ScanSessionTest, AMachineThatDidNotOpenIsAFaultThatSaysWhyAndResumeOpensIt) {
  const auto link = dir_ / "grbl";
  build_from(scan_config_text(dir_ / "state", "driver = \"grbl\"\n[machine.serial]\ndevice = \"" + link.string() + "\"\n",
                              "radial", 3.0, ""),
             /*open=*/false);
  ASSERT_TRUE(session_->start(std::nullopt).ok());
  ASSERT_EQ(wait_for({ScanState::fault, ScanState::done}), ScanState::fault);
  // Why it will not open, naming the link: not "open the device first".
  const auto faulted = record_->status();
  EXPECT_NE(faulted.fault_reason.find(link.string()), std::string::npos) << faulted.fault_reason;
  EXPECT_EQ(faulted.fault_reason.find("open the device first"), std::string::npos) << faulted.fault_reason;
  // The operator plugs the table in and resumes: the scan opens it and runs.
  GrblTable table(link);
  ASSERT_TRUE(session_->resume().ok());
  ASSERT_EQ(wait_for({ScanState::done}), ScanState::done)
      << record_->status().fault_reason << ::testing::PrintToString(record_->status().warnings);
  EXPECT_EQ(record_->status().levels_done, 10);
  expect_closed_skin(0);
}

TEST_F(ScanSessionTest, RefusesAPlanOutsideTheEnvelope) {
  build();
  auto refused = session_->start(plan({{"z_min", 1.0}, {"z_max", 500.0}}));
  ASSERT_FALSE(refused.ok());
  EXPECT_EQ(refused.error().kind, protocol::ServiceErrorKind::unprocessable);
}

// ---- the plan posted to the API

/// What a scan did: its hits (bit for bit), its levels and its mesh.
struct Outcome {
  std::vector<drivers::Vec3> hits;
  std::vector<double> levels;
  std::vector<reconstruct::Point3> vertices;
  bool operator==(const Outcome&) const = default;
};

class ScanPlanTest : public ScanSessionTest {
protected:
  /// Runs one scan to its end on a fresh daemon made from `text`, with
  /// `posted` as the API's plan, and says what it did.
  Outcome run(const std::string& text, const std::optional<nlohmann::json>& posted) {
    session_.reset();
    if (device_) device_->close();
    std::filesystem::remove_all(dir_ / "state");
    build_from(text);
    auto started = session_->start(posted ? std::optional(plan(*posted)) : std::nullopt);
    EXPECT_TRUE(started.ok()) << (started.ok() ? "" : started.error().message);
    if (!started.ok()) return {};
    EXPECT_EQ(session_->wait(), ScanState::done) << record_->status().fault_reason;
    Outcome out;
    auto journal = read_journal(session_->scan_dir() / "journal.lj");
    EXPECT_TRUE(journal.ok());
    if (journal.ok())
      for (const auto& r : journal->records)
        if (const auto* hit = std::get_if<journal::Hit>(&r)) out.hits.push_back(hit->position);
    for (const auto& level : record_->levels()) out.levels.push_back(level["z"].get<double>());
    if (auto mesh = record_->mesh()) out.vertices = mesh->vertices;
    return out;
  }
};

/// One [scan] field: its value in a posted plan, and the [scan] lines that
/// configure the same in the file (replacing the base's lines of those keys),
/// on a base config and part where the field changes the scan.
struct PlanField {
  const char* name;
  nlohmann::json value;
  std::string lines;
  const char* strategy;   ///< the base config's
  std::string base_lines;  ///< [scan] lines of the base (replacing its own)
  std::string part;        ///< the [sim] part lines, placed at (150, 150, 0)
};

PlanField field(const char* name, nlohmann::json value, std::string lines, const char* strategy = "radial",
                std::string base_lines = "", std::string part = "object = \"sphere:20\"\n") {
  return {name, std::move(value), std::move(lines), strategy, std::move(base_lines), std::move(part)};
}

/// CGAL's knot1.off, 75 mm across: at 4 mm levels, slabs with several
/// critical transitions between their two levels ask for a level between
/// (adaptive refinement; six of them at the first depth). CGAL's handle at
/// 60 mm, used before, asks for none since the acquisition walk (issue 16)
/// and the joins (issue 20).
std::string refinement_part() {
  return "object = \"" + std::string(LAMINA_CGAL_MESHES) + "/knot1.off\"\nscale = 75\n";
}

/// `text` with `lines` in its [scan] table, in place of the lines there of
/// the keys `lines` sets (and of spacing, when levels replaces it).
std::string with_scan_lines(std::string text, const std::string& lines) {
  const auto scan = text.find("[scan]\n") + 7;
  std::vector<std::string> keys;
  for (std::size_t at = 0; at < lines.size(); at = lines.find('\n', at) + 1) {
    keys.push_back(lines.substr(at, lines.find(" = ", at) - at));
    if (keys.back() == "levels") keys.push_back("spacing");
  }
  for (const auto& key : keys) {
    // From the newline that ends the [scan] header: the table's first line too.
    const auto at = text.find("\n" + key + " = ", scan - 1);
    const auto end = text.find("\n[", scan - 1);
    if (at != std::string::npos && at < end) text.erase(at + 1, text.find('\n', at + 1) - at);
  }
  return text.insert(scan, lines);
}

class ScanPlanFieldTest : public ScanPlanTest, public ::testing::WithParamInterface<PlanField> {};

// Every field the API accepts takes effect: a scan started with the field
// posted does exactly what a scan configured with it in the file does (the
// same hits, bit for bit, the same levels and mesh), and not what the
// configured plan without it does.
TEST_P(ScanPlanFieldTest, APostedFieldDoesWhatTheSameFieldInTheConfigDoes) {
  const PlanField& field = GetParam();
  std::string base = with_scan_lines(config_text(dir_ / "state", 0, field.strategy), field.base_lines);
  const std::string sphere = "object = \"sphere:20\"\n";
  base.replace(base.find(sphere), sphere.size(), field.part);
  const Outcome configured = run(base, std::nullopt);
  const Outcome posted = run(base, nlohmann::json{{field.name, field.value}});
  const auto status = record_->status();
  ASSERT_TRUE(status.plan);
  const nlohmann::json shown = *status.plan;
  ASSERT_TRUE(shown.contains(field.name)) << shown.dump();
  // The plan in force shows the value as applied (a normal comes back unit length).
  if (field.value.is_number()) {
    EXPECT_NEAR(shown[field.name].get<double>(), field.value.get<double>(), 1e-12);
  } else if (std::string(field.name) == "normal") {
    const double length = std::hypot(field.value[0].get<double>(), field.value[1].get<double>(),
                                     field.value[2].get<double>());
    for (int axis = 0; axis < 3; ++axis)
      EXPECT_NEAR(shown["normal"][axis].get<double>(), field.value[axis].get<double>() / length, 1e-12) << shown.dump();
  } else {
    EXPECT_EQ(shown[field.name], field.value) << shown.dump();
  }
  const Outcome in_file = run(with_scan_lines(base, field.lines), std::nullopt);
  ASSERT_FALSE(posted.hits.empty());
  EXPECT_TRUE(posted == in_file) << field.name << ": the posted plan and the config differ (" << posted.hits.size()
                                 << " vs " << in_file.hits.size() << " hits, " << posted.levels.size() << " vs "
                                 << in_file.levels.size() << " levels)";
  EXPECT_FALSE(posted == configured) << field.name << " = " << field.value.dump() << " changed nothing";
}

// A radial sweep whose region cuts the part (sphere:20 at (150, 150), 130 to
// 170 mm across): a ray whose way to its start met the part never swept
// that start, so the next ray comes from above by a free way, never by a
// plain move back along it. Before, the machine refused 102 plain moves
// into the part on the first of these (each a crash on a GRBL table) and
// a level start under the sphere's overhang blocked every later step.
TEST_F(ScanPlanTest, ARadialSweepOfAPartTheRegionCutsNeverDrivesIntoIt) {
  for (const std::string lines : {"region_min = [140, 110]\n", "region_max = [160, 190]\n",
                                  "region_min = [135, 140]\nregion_max = [190, 190]\n"}) {
    session_.reset();
    if (device_) device_->close();
    std::filesystem::remove_all(dir_ / "state");
    build_from(with_scan_lines(config_text(dir_ / "state", 0, "radial"), lines));
    ASSERT_TRUE(session_->start(std::nullopt).ok()) << lines;
    ASSERT_EQ(session_->wait(), ScanState::done) << lines << record_->status().fault_reason;
    const auto probing = record_->report()["probing"];
    EXPECT_EQ(probing["refused_moves"].get<std::uint64_t>(), 0u) << lines << probing.dump();
    // What lies outside the region is not scanned, and a region that cuts
    // the part is the operator's mistake: the bar here is safety. With the
    // part's edge just inside or outside the border, the levels still close
    // (z = 2 finds 3 hits and no contour under the sphere, cut or not).
    if (lines.find("135") == std::string::npos) {
      EXPECT_GE(record_->status().levels_done, 9) << lines;
    }
  }
}

INSTANTIATE_TEST_SUITE_P(
    EveryScanField, ScanPlanFieldTest,
    // Levels along the tilted normal: at z = 2 the region's far side
    // (y = 190) would lie 3.5 mm under the table, so they start at 10.
    ::testing::Values(field("normal", {0, 0.05, 1}, "normal = [0, 0.05, 1]\n", "radial", "z_min = 10.0\n"),
                      field("z_min", 10.0, "z_min = 10.0\n"), field("z_max", 30.0, "z_max = 30.0\n"),
                      field("spacing", 6.0, "spacing = 6.0\n"), field("levels", 5, "levels = 5\n"),
                      field("strategy", "contour-follow", "strategy = \"contour-follow\"\n"),
                      field("point_spacing", 2.0, "point_spacing = 2.0\n"),
                      field("region_min", {140, 110}, "region_min = [140, 110]\n"),
                      field("region_max", {190, 160}, "region_max = [190, 160]\n"),
                      // Refinement needs a slab that asks for a level: the sphere has none.
                      field("adaptive", true, "adaptive = true\n", "contour-follow", "", refinement_part()),
                      field("max_refine_depth", 0, "max_refine_depth = 0\n", "contour-follow",
                                "adaptive = true\n", refinement_part()),
                      // A box's corners spread radial hits beyond 1.1 point spacings.
                      field("gap_factor", 1.1, "gap_factor = 1.1\n", "radial", "",
                                "object = \"box:40,40,30\"\n"),
                      // False touches the default spike distance (1.5 point spacings) lets through.
                      field("outlier_distance", 0.05, "outlier_distance = 0.05\n", "radial", "",
                                "object = \"sphere:20\"\nfaults = \"false-touch=0.03\"\n"),
                      // Contour-follow shortens its steps at a box's corners.
                      field("curvature_spacing", true, "curvature_spacing = true\n", "contour-follow", "",
                                "object = \"box:40,40,30\"\n")),
    [](const auto& info) { return std::string(info.param.name); });

TEST_F(ScanPlanTest, APostedPlanAppliesToItsOwnScanOnly) {
  const std::string text = config_text(dir_ / "state", 0, "radial");
  build_from(text);
  ASSERT_TRUE(session_->start(plan({{"levels", 3}})).ok());
  EXPECT_EQ(session_->wait(), ScanState::done);
  auto status = record_->status();
  ASSERT_TRUE(status.plan);
  EXPECT_EQ(status.plan->levels, 3);
  EXPECT_FALSE(status.plan->spacing);
  EXPECT_EQ(status.levels_done, 3);
  // The next scan with no body: the configured 10 levels, 4 mm apart.
  ASSERT_TRUE(session_->start(std::nullopt).ok());
  EXPECT_EQ(session_->wait(), ScanState::done);
  status = record_->status();
  EXPECT_EQ(status.levels_done, 10);
  ASSERT_TRUE(status.plan);
  EXPECT_FALSE(status.plan->levels);
  EXPECT_EQ(status.plan->spacing, 4.0);
  EXPECT_EQ(status.plan->strategy, "radial");
  EXPECT_EQ(status.plan->region_min, (std::array<double, 2>{110, 110}));
}

TEST_F(ScanPlanTest, APlanTheConfigWouldRefuseIsRefusedWithItsLine) {
  build();
  auto refused = session_->start(protocol::PlanRequest{{{"levels", 1}}, {{"levels", 2}}});
  ASSERT_FALSE(refused.ok());
  EXPECT_EQ(refused.error().kind, protocol::ServiceErrorKind::invalid_argument);
  EXPECT_EQ(refused.error().field, "levels");
  EXPECT_EQ(refused.error().message, "request body:2: scan.levels: must be in [2, 100000] (got 1)");
  refused = session_->start(plan({{"z_max", 150.0}}));
  ASSERT_FALSE(refused.ok());
  EXPECT_EQ(refused.error().kind, protocol::ServiceErrorKind::unprocessable) << refused.error().message;
  EXPECT_EQ(refused.error().field, "z_max");
  EXPECT_EQ(session_->state(), ScanState::idle) << "a refused plan starts nothing";
}

}  // namespace
}  // namespace lamina::daemon
