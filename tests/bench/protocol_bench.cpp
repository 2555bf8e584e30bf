// Protocol figures, on loopback with the real Server and the fake service:
//  - BM_FetchBinaryPly: GET /api/v1/mesh?format=ply of a 100,000-triangle
//    mesh, a fresh connection each time as laminactl does (target <= 20 ms).
//  - BM_PublishEvent/W: the publisher's cost of one event with W watchers
//    connected (Time/CPU: what the scan thread pays in publish()), and
//    io_cpu_us_per_event: CPU the server's io thread spends writing that event
//    to all W watchers. Their sum per event, times the scan's event rate, is
//    the daemon's overhead of W watchers. The watchers are reader threads in
//    this process (their CPU is not counted: it is the clients').
//   ./build/release/tests/bench/bench_protocol

#include <pthread.h>
#include <time.h>

#include <atomic>
#include <thread>

#include <benchmark/benchmark.h>
#include <boost/asio/io_context.hpp>

#include "protocol/client.hpp"
#include "protocol/server.hpp"
#include "protocol/sha256.hpp"
#include "protocol/tokens.hpp"
#include "tests/protocol/fake_scan_service.hpp"

namespace {

using namespace lamina::protocol;

struct Harness {
  explicit Harness(ServerOptions options = {}) {
    options.port = 0;
    options.max_connections = 1024;
    options.max_unauthenticated_connections = 1024;  // watchers connect faster than their upgrades are served
    options.max_connections_per_address = 1024;
    hub = std::make_shared<EventHub>();
    service = std::make_shared<testing::FakeScanService>(hub, testing::FakeScanOptions{.run_scans = false});
    auto tokens = std::make_shared<const TokenStore>(TokenStore::parse("viewer " + sha256_hex("bench") + "\n"));
    server = std::make_unique<Server>(io, options, service, tokens, hub, nullptr);
    server->start();
    thread = std::thread([this] { io.run(); });
    client.endpoint.port = std::to_string(server->port());
    client.token = "bench";
  }
  ~Harness() {
    server->stop();
    work.reset();
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    io.stop();
    thread.join();
    server.reset();
  }
  boost::asio::io_context io;
  boost::asio::executor_work_guard<boost::asio::io_context::executor_type> work = boost::asio::make_work_guard(io);
  std::shared_ptr<EventHub> hub;
  std::shared_ptr<testing::FakeScanService> service;
  std::unique_ptr<Server> server;
  std::thread thread;
  ClientOptions client;
};

void BM_FetchBinaryPly(benchmark::State& state) {
  Harness harness;
  harness.service->set_mesh_triangles(static_cast<std::size_t>(state.range(0)));
  // The daemon encodes once per revision; the figure is the serving.
  if (http_request(harness.client, "GET", "/api/v1/mesh?format=ply").status != 200) state.SkipWithError("no mesh");
  std::size_t bytes = 0;
  for (auto _ : state) {
    const HttpReply reply = http_request(harness.client, "GET", "/api/v1/mesh?format=ply");
    if (reply.status != 200) state.SkipWithError("mesh fetch failed");
    bytes = reply.body.size();
    benchmark::DoNotOptimize(reply.body.data());
  }
  state.counters["mesh_bytes"] = static_cast<double>(bytes);
  state.SetBytesProcessed(static_cast<std::int64_t>(bytes) * state.iterations());
}
BENCHMARK(BM_FetchBinaryPly)->Arg(100'000)->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(2.0);

void BM_PublishEvent(benchmark::State& state) {
  const int watchers = static_cast<int>(state.range(0));
  ServerOptions options;
  options.ws_queue_events = 1 << 16;  // measure cost, not the drop policy
  Harness harness(options);
  std::atomic<std::uint64_t> received{0};
  std::vector<std::thread> readers;
  std::vector<std::unique_ptr<EventStream>> streams;
  for (int i = 0; i < watchers; ++i) streams.push_back(std::make_unique<EventStream>(harness.client, std::nullopt));
  while (harness.hub->subscriber_count() < static_cast<std::size_t>(watchers))
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  for (auto& stream : streams)
    readers.emplace_back([&received, &stream] {
      try {
        for (;;) {
          stream->next();
          received.fetch_add(1, std::memory_order_relaxed);
        }
      } catch (const ClientError&) {
      }
    });
  const nlohmann::json fields = {{"level", 12}, {"z", 25.0}, {"contours", 2}, {"hits", 140}};
  clockid_t io_clock{};
  pthread_getcpuclockid(harness.thread.native_handle(), &io_clock);
  const auto io_cpu_seconds = [&] {
    timespec now{};
    clock_gettime(io_clock, &now);
    return static_cast<double>(now.tv_sec) + 1e-9 * static_cast<double>(now.tv_nsec);
  };
  const double io_cpu_before = io_cpu_seconds();
  const auto began = std::chrono::steady_clock::now();
  std::uint64_t published = 0;
  for (auto _ : state) {
    harness.hub->publish(EventType::level_done, fields);
    ++published;
  }
  const std::uint64_t expected = published * static_cast<std::uint64_t>(watchers);
  while (received.load() < expected && std::chrono::steady_clock::now() - began < std::chrono::seconds(60))
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - began).count();
  state.counters["io_cpu_us_per_event"] = 1e6 * (io_cpu_seconds() - io_cpu_before) / static_cast<double>(published);
  state.counters["delivered_per_s"] = static_cast<double>(published) / seconds;
  state.counters["lost"] = static_cast<double>(expected - std::min(expected, received.load()));
  harness.server->stop();
  for (auto& reader : readers) reader.join();
}
BENCHMARK(BM_PublishEvent)->Arg(0)->Arg(1)->Arg(100)->Unit(benchmark::kMicrosecond)->UseRealTime()->Iterations(2000);

}  // namespace
