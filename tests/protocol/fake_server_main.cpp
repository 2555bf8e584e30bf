// protocol-fake-server: the real protocol Server on top of FakeScanService,
// for the scenario scripts (curl, python websockets, laminactl). A posted
// plan goes through the daemon's own [scan] reader, against the machine of
// --config FILE (default: the config defaults), so the fake refuses what
// laminad refuses, with the same errors.
// usage: protocol-fake-server --tokens FILE [--config FILE] [--port N] [--levels N] [--level-ms MS]
//          [--header-timeout-ms MS] [--idle-timeout-ms MS] [--max-connections N] [--max-unauthenticated N]
//          [--max-per-address N]
//          [--max-body BYTES] [--history N] [--ws-queue N] [--mesh-triangles N]
// Prints "listening on 127.0.0.1:PORT" once it accepts connections.

#include <cstdio>
#include <cstdlib>
#include <string>
#include <thread>
#include <vector>

#include <boost/asio/io_context.hpp>
#include <boost/asio/signal_set.hpp>
#include <boost/program_options.hpp>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include "daemon/config.hpp"
#include "daemon/scan_settings.hpp"
#include "protocol/event_hub.hpp"
#include "protocol/level.hpp"
#include "protocol/server.hpp"
#include "protocol/tokens.hpp"
#include "tests/protocol/fake_scan_service.hpp"

int main(int argc, char** argv) {
  using namespace lamina::protocol;
  ServerOptions options;
  options.port = 0;
  testing::FakeScanOptions scan;
  std::string tokens_file, config_file;
  EventHubOptions hub_options;
  std::size_t mesh_triangles = 1000;
  namespace po = boost::program_options;
  using ms = std::chrono::milliseconds::rep;
  ms level_ms = scan.level_time.count(), header_ms = options.header_timeout.count(),
     idle_ms = options.idle_timeout.count();
  po::options_description named;
  named.add_options()                                                                //
      ("help", "")                                                                  //
      ("tokens", po::value(&tokens_file))                                           //
      ("config", po::value(&config_file))                                           //
      ("port", po::value(&options.port))                                            //
      ("levels", po::value(&scan.levels))                                           //
      ("level-ms", po::value(&level_ms))                                            //
      ("header-timeout-ms", po::value(&header_ms))                                  //
      ("idle-timeout-ms", po::value(&idle_ms))                                      //
      ("max-connections", po::value(&options.max_connections))                      //
      ("max-unauthenticated", po::value(&options.max_unauthenticated_connections))  //
      ("max-per-address", po::value(&options.max_connections_per_address))          //
      ("max-body", po::value(&options.max_body_bytes))                              //
      ("history", po::value(&hub_options.history_events))                           //
      ("ws-queue", po::value(&options.ws_queue_events))                             //
      ("mesh-triangles", po::value(&mesh_triangles));
  try {
    const int style = po::command_line_style::default_style & ~po::command_line_style::allow_guessing;
    po::variables_map values;
    po::store(po::command_line_parser(argc, argv).options(named).style(style).run(), values);
    po::notify(values);
    if (values.count("help")) {
      std::puts("usage: protocol-fake-server --tokens FILE [--config FILE] [--port N] [--levels N] [--level-ms MS] ...");
      return 0;
    }
  } catch (const po::error& e) {
    std::fprintf(stderr, "protocol-fake-server: %s\n", e.what());
    return 2;
  }
  scan.level_time = std::chrono::milliseconds(level_ms);
  options.header_timeout = std::chrono::milliseconds(header_ms);
  options.idle_timeout = std::chrono::milliseconds(idle_ms);
  if (tokens_file.empty()) {
    std::fprintf(stderr, "protocol-fake-server: --tokens FILE is required\n");
    return 2;
  }
  try {
    auto logger = spdlog::stderr_color_mt("protocol");
    logger->set_level(spdlog::level::debug);
    auto tokens = std::make_shared<const TokenStore>(TokenStore::load(tokens_file));
    const lamina::daemon::Config config = config_file.empty() ? lamina::daemon::parse_config("", "defaults.toml")
                                                              : lamina::daemon::load_config(config_file);
    // With --config, its [scan] is the configured plan (--levels is then
    // unused), as laminad's would be; without, --levels levels on the
    // default machine.
    if (!config_file.empty()) scan.plan = lamina::daemon::to_plan(config.scan);
    scan.plan_reader = [config](const ScanPlan& configured, const PlanRequest& plan) -> Result<ScanPlan> {
      lamina::daemon::Config base = config;
      base.scan.z_min = configured.z_min;
      base.scan.z_max = configured.z_max;
      base.scan.levels = configured.levels;
      base.scan.spacing = configured.spacing;
      try {
        return lamina::daemon::to_plan(lamina::daemon::apply_plan(base, plan));
      } catch (const lamina::daemon::ConfigError& e) {
        std::string field = e.option();
        if (field.starts_with("scan.")) field.erase(0, 5);
        return ServiceError{e.beyond_machine() ? ServiceErrorKind::unprocessable : ServiceErrorKind::invalid_argument,
                            e.what(), field};
      }
    };
    auto hub = std::make_shared<EventHub>(hub_options);
    auto service = std::make_shared<testing::FakeScanService>(hub, scan);
    service->set_mesh_triangles(mesh_triangles);
    LevelPayload level;
    level.z = 1.0;
    level.contours = {ContourPayload{{{90, 90}, {110, 90}, {110, 110}, {90, 110}}, 0, -1, false, 400}};
    level.transition_above = TransitionAbove{{"tube"}, false, 3.0};
    service->set_levels(nlohmann::json::array({level}));
    boost::asio::io_context io;
    Server server(io, options, service, tokens, hub, logger);
    server.start();
    std::printf("listening on 127.0.0.1:%u\n", server.port());
    std::fflush(stdout);
    boost::asio::signal_set signals(io, SIGINT, SIGTERM);
    signals.async_wait([&](const boost::system::error_code&, int) {
      server.stop();
      io.stop();
    });
    std::thread second([&] { io.run(); });
    io.run();
    second.join();
  } catch (const std::exception& error) {
    std::fprintf(stderr, "protocol-fake-server: %s\n", error.what());
    return 1;
  }
  return 0;
}
