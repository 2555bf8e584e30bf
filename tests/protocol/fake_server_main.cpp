// protocol-fake-server: the real protocol Server on top of FakeScanService,
// for the scenario scripts (curl, python websockets, laminactl).
// usage: protocol-fake-server --tokens FILE [--port N] [--levels N] [--level-ms MS]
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
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include "protocol/event_hub.hpp"
#include "protocol/server.hpp"
#include "protocol/tokens.hpp"
#include "tests/protocol/fake_scan_service.hpp"

int main(int argc, char** argv) {
  using namespace lamina::protocol;
  ServerOptions options;
  options.port = 0;
  testing::FakeScanOptions scan;
  std::string tokens_file;
  EventHubOptions hub_options;
  std::size_t mesh_triangles = 1000;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    if (arg == "--help") {
      std::puts("usage: protocol-fake-server --tokens FILE [--port N] [--levels N] [--level-ms MS] ...");
      return 0;
    }
    if (i + 1 >= argc) {
      std::fprintf(stderr, "protocol-fake-server: %s needs a value\n", arg.c_str());
      return 2;
    }
    const std::string value = argv[++i];
    const auto number = [&] { return std::stoull(value); };
    if (arg == "--tokens") tokens_file = value;
    else if (arg == "--port") options.port = static_cast<std::uint16_t>(number());
    else if (arg == "--levels") scan.levels = static_cast<int>(number());
    else if (arg == "--level-ms") scan.level_time = std::chrono::milliseconds(number());
    else if (arg == "--header-timeout-ms") options.header_timeout = std::chrono::milliseconds(number());
    else if (arg == "--idle-timeout-ms") options.idle_timeout = std::chrono::milliseconds(number());
    else if (arg == "--max-connections") options.max_connections = number();
    else if (arg == "--max-unauthenticated") options.max_unauthenticated_connections = number();
    else if (arg == "--max-per-address") options.max_connections_per_address = number();
    else if (arg == "--max-body") options.max_body_bytes = number();
    else if (arg == "--history") hub_options.history_events = number();
    else if (arg == "--ws-queue") options.ws_queue_events = number();
    else if (arg == "--mesh-triangles") mesh_triangles = number();
    else {
      std::fprintf(stderr, "protocol-fake-server: unknown option %s\n", arg.c_str());
      return 2;
    }
  }
  if (tokens_file.empty()) {
    std::fprintf(stderr, "protocol-fake-server: --tokens FILE is required\n");
    return 2;
  }
  try {
    auto logger = spdlog::stderr_color_mt("protocol");
    logger->set_level(spdlog::level::debug);
    auto tokens = std::make_shared<const TokenStore>(TokenStore::load(tokens_file));
    auto hub = std::make_shared<EventHub>(hub_options);
    auto service = std::make_shared<testing::FakeScanService>(hub, scan);
    service->set_mesh_triangles(mesh_triangles);
    service->set_levels(nlohmann::json::array({{{"index", 0}, {"z", 1.0}, {"contours", 1}, {"transition", "tube"}}}));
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
