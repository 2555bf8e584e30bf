// laminad: wires the parts and runs the io_contexts (docs/ARCHITECTURE.md: from a touch to a mesh revision).
//
//   config ─► device ─► ScanSession ─► ScanRecord ─► DaemonService ─► protocol::Server
//                                           └────────► EventHub ─────────┘
//   device: its own io_context and thread; the server: two threads of another.

#include <csignal>
#include <cstdio>
#include <fstream>
#include <future>
#include <string>
#include <thread>
#include <vector>

#include <boost/asio/executor_work_guard.hpp>
#include <boost/asio/io_context.hpp>
#include <boost/asio/signal_set.hpp>

#include "daemon/cli.hpp"
#include "daemon/config.hpp"
#include "daemon/device_factory.hpp"
#include "daemon/finished_scan.hpp"
#include "daemon/logging.hpp"
#include "daemon/scan_parts.hpp"
#include "daemon/scan_record.hpp"
#include "daemon/scan_session.hpp"
#include "daemon/service.hpp"
#include "drivers/sync.hpp"
#include "lamina/version.hpp"
#include "protocol/event_hub.hpp"
#include "protocol/server.hpp"
#include "protocol/tokens.hpp"

int main(int argc, char** argv) {
  using namespace lamina::daemon;
  CommandLine line;
  try {
    line = parse_command_line(std::vector<std::string>(argv + 1, argv + argc));
    if (line.log_level) (void)parse_log_level(*line.log_level);
  } catch (const std::invalid_argument& e) {
    std::fprintf(stderr, "laminad: %s (try --help)\n", e.what());
    return 2;
  }
  if (line.help) {
    std::fputs(k_laminad_usage, stdout);
    return 0;
  }
  if (line.version) {
    std::printf("laminad %s\n", lamina::k_version);
    return 0;
  }

  const bool start_at_once = line.once || line.start;
  if (start_at_once && line.out_dir) {
    // What DIR holds after this run is this run's: results appear there when
    // its scan is done, and an earlier run's must not pass for them (that
    // run's own copies stay in its scan folder under state_dir).
    // A scan folder is left alone: its results are the only copy.
    const std::filesystem::path out(*line.out_dir);
    std::error_code ec;
    if (!std::filesystem::exists(out / "journal.lj", ec))
      for (const char* name : {"mesh.ply", "report.json"}) std::filesystem::remove(out / name, ec);
  }

  Config config;
  try {
    config = load_config(line.config_path);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "laminad: %s\n", e.what());
    return 2;
  }
  if (line.time_scale) {
    if (config.machine.driver != DriverKind::sim) {
      std::fprintf(stderr, "laminad: --time-scale is for the in-process simulated machine (machine.driver = \"sim\"), "
                           "and %s drives \"%s\"\n", line.config_path.c_str(), to_string(config.machine.driver));
      return 2;
    }
    config.sim.time_scale = *line.time_scale;
  }
  auto log = make_stderr_logger("laminad", parse_log_level(line.log_level.value_or(config.daemon.log_level)));

  // Two io_contexts: the API's (two threads) and the machine's (one thread of
  // its own), so that no number of web clients ever delays a driver's timer
  // or a reply from the machine.
  // device_io first: it outlives io, whose pending handlers may hold the
  // last reference to the device (and its timers on device_io).
  boost::asio::io_context device_io;
  boost::asio::io_context io;
  auto work = boost::asio::make_work_guard(io);
  auto device_work = boost::asio::make_work_guard(device_io);
  std::vector<std::thread> threads;
  // A handler that throws ends run() on its thread: log it and run on, so
  // that no request can end the daemon (the handler's session is gone).
  auto run_guarded = [log](boost::asio::io_context& context, const char* what) {
    for (;;) {
      try {
        context.run();
        return;
      } catch (const std::exception& e) {
        log->error("{}: a handler threw ({}); running on", what, e.what());
      } catch (...) {
        log->error("{}: a handler threw; running on", what);
      }
    }
  };
  auto stop_threads = [&] {
    work.reset();
    device_work.reset();
    io.stop();
    device_io.stop();
    for (auto& t : threads) t.join();
    threads.clear();
  };
  for (int i = 0; i < 2; ++i) threads.emplace_back([&] { run_guarded(io, "API thread"); });
  threads.emplace_back([&] { run_guarded(device_io, "machine thread"); });

  std::shared_ptr<lamina::drivers::Device> device;
  try {
    device = make_device(config, device_io.get_executor(), log);
  } catch (const std::exception& e) {
    log->error("{}", e.what());
    stop_threads();
    return 2;
  }
  auto opened = lamina::drivers::wait<void>([&](auto handler) { device->open(handler); });
  if (!opened) log->error("cannot open the machine ({}): {}", device->info().name, opened.error().message);
  else log->info("machine: {}", device->info().name);

  lamina::protocol::TokenStore tokens;
  try {
    if (std::filesystem::exists(config.auth.tokens_file)) tokens = lamina::protocol::TokenStore::load(config.auth.tokens_file);
    else
      log->warn("no tokens file at {}: every API call is refused (401); create one with "
                "`laminactl token add --role operator --tokens-file {}`",
                config.auth.tokens_file.string(), config.auth.tokens_file.string());
  } catch (const std::exception& e) {
    log->error("{}", e.what());
    stop_threads();
    return 2;
  }

  auto hub = std::make_shared<lamina::protocol::EventHub>(lamina::protocol::EventHubOptions{config.http.event_history});
  auto record = std::make_shared<ScanRecord>(hub);
  record->set_device(opened ? "idle" : "disconnected: " + opened.error().message);
  record->set_device_summary(device_summary(config, device->info()));
  auto session = std::make_shared<ScanSession>(
      config, ScanSessionParts{device, make_walker_factory(config), make_level_assembler(config), record, log});
  if (start_at_once && line.out_dir) session->set_results_dir(*line.out_dir);
  auto service = std::make_shared<DaemonService>(record, session);
  // The last scan, when it has ended (done or aborted), stays served after a
  // restart: its status, mesh and report. An unfinished one resumes below.
  if (auto last = FinishedScan::load_newest(config.daemon.state_dir, log)) {
    record->continue_revisions(last->mesh_revision());
    service->restore(std::make_shared<const FinishedScan>(std::move(*last)));
  }

  lamina::protocol::ServerOptions server_options;
  server_options.address = config.daemon.listen_host;
  server_options.port = config.daemon.listen_port;
  server_options.max_body_bytes = config.http.max_body_bytes;
  server_options.max_connections = config.http.max_connections;
  server_options.max_operator_connections = config.http.max_operator_connections;
  server_options.max_unauthenticated_connections = config.http.max_unauthenticated_connections;
  server_options.max_connections_per_address = config.http.max_connections_per_address;
  const auto ms = [](double s) { return std::chrono::milliseconds(static_cast<long>(s * 1000)); };
  server_options.max_header_bytes = static_cast<std::uint32_t>(config.http.max_header_bytes);
  server_options.header_timeout = ms(config.http.header_timeout_s);
  server_options.body_timeout = ms(config.http.request_timeout_s);
  server_options.idle_timeout = ms(config.http.idle_timeout_s);
  server_options.write_timeout = ms(config.http.write_timeout_s);
  server_options.ws_queue_events = config.http.ws_queue_events;
  server_options.ws_idle_timeout = ms(config.http.ws_idle_timeout_s);
  server_options.ws_max_incoming_bytes = config.http.ws_max_incoming_bytes;
  lamina::protocol::Server server(io, server_options, service,
                                  std::make_shared<const lamina::protocol::TokenStore>(tokens), hub, log);
  try {
    server.start();
  } catch (const std::exception& e) {
    log->error("cannot serve the API: {}", e.what());
    session.reset();
    stop_threads();
    return 2;
  }
  log->info("live view: http://{}:{}/  (API http://{}:{}/api/v1/status)", config.daemon.listen_host, server.port(),
            config.daemon.listen_host, server.port());

  bool interrupted = false;
  boost::asio::signal_set signals(io, SIGINT, SIGTERM);
  std::promise<void> signalled;
  signals.async_wait([&](const boost::system::error_code& ec, int signal) {
    if (ec) return;
    log->info("signal {}: stopping (the journal is flushed; a scan in progress resumes on the next start)", signal);
    interrupted = true;
    signalled.set_value();
  });

  int exit_code = 0;
  auto resumed = session->resume_from_journal();
  if (start_at_once && !resumed) {
    auto started = session->start(std::nullopt);
    if (!started) {
      log->error("cannot start the scan: {}", started.error().message);
      exit_code = 1;
    } else {
      log->info("scan {} started", started.value());
    }
  }
  if (line.once) {
    if (exit_code == 0) {
      // Until the scan ends (done, aborted, or a fault: --once does not wait
      // for an operator) or a signal arrives.
      auto signalled_future = signalled.get_future();
      auto ended = [&] {
        const auto s = session->state();
        return s == lamina::protocol::ScanState::done || s == lamina::protocol::ScanState::aborted ||
               s == lamina::protocol::ScanState::fault;
      };
      while (!ended() && signalled_future.wait_for(std::chrono::milliseconds(50)) != std::future_status::ready) {
      }
      if (!interrupted) signals.cancel();
      if (session->state() != lamina::protocol::ScanState::done) session->shutdown();
      session->wait();
      const auto state = session->state();
      const auto out = line.out_dir ? std::filesystem::path(*line.out_dir) : session->scan_dir();
      if (state == lamina::protocol::ScanState::done) {
        // The session wrote the results before it marked the scan finished.
        if (!std::filesystem::exists(out / "mesh.ply") || !std::filesystem::exists(out / "report.json")) {
          log->error("the scan is done but its results are missing from {}", out.string());
          exit_code = 1;
        }
      } else {
        log->error("scan ended in state {}{}", lamina::protocol::to_string(state),
                   record->status().fault_reason.empty() ? "" : ": " + record->status().fault_reason);
        exit_code = 1;
        // A done scan that could not write all of its results leaves none.
        std::error_code ec;
        if (line.out_dir) std::filesystem::remove(out / "mesh.ply", ec);
      }
    }
  } else if (exit_code == 0) {
    signalled.get_future().wait();
    session->shutdown();
  }

  server.stop();
  session.reset();
  device->close();
  stop_threads();
  return exit_code;
}
