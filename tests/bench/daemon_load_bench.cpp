// The real laminad (the build's daemon/laminad, as a separate process, on
// config/demo.toml's in-process simulated machine) with clients attached
// over loopback.
//
// BM_MeshFetchersAndTheScan/ROUNDS: the same time-scaled scan (sim.time_scale
// = 20, 6 levels of the demo sphere), alternately alone and with 50 clients
// fetching the mesh as fast as they can on kept-alive connections. Prints the
// median of (scan wall time with the clients) / (alone) over the rounds
// (target: at most 1.05), each round's pair, the clients' requests/s, p99
// latency and errors, and laminad's CPU seconds per scan.
//   ./build/release/tests/bench/bench_daemon_load --benchmark_filter=MeshFetchers
//
// BM_SoakScans/SCANS: scans back to back (time_scale = 0, 8 levels each) with
// clients attached all along (4 WebSocket watchers, 2 mesh fetchers, a status
// poller). Prints laminad's RSS after the first scan, after the tenth and
// after the last, its growth per scan over scans 10..N (least squares) and
// its peak RSS.
//   ./build/release/tests/bench/bench_daemon_load --benchmark_filter=Soak
//
// BM_StopUnderAViewerCrowd/ROUNDS: a time-scaled scan (sim.time_scale = 20)
// the operator stops with POST /api/v1/machine/stop and aborts, ROUNDS times
// alone and ROUNDS times while the viewers' whole budget is held (48 viewer
// WebSockets and 16 viewers fetching the mesh as fast as they can: 64 =
// max_connections) and 64 idle connections without a token sit open. Prints
// the medians and worst of: the stop's answer, the time until the status says
// paused, and the abort's answer; and how many operator calls were refused.
//   ./build/release/tests/bench/bench_daemon_load --benchmark_filter=StopUnder
//
// The machine is shared: the ratios compare runs within one process, and
// the load average is printed with them.

#include <benchmark/benchmark.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <mutex>
#include <optional>
#include <regex>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <boost/asio/connect.hpp>
#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <nlohmann/json.hpp>

#include "protocol/client.hpp"
#include "protocol/sha256.hpp"

namespace {

namespace net = boost::asio;
namespace beast = boost::beast;
namespace http = boost::beast::http;
using tcp = net::ip::tcp;
using Clock = std::chrono::steady_clock;
using nlohmann::json;

const std::string k_operator = "bench-operator-token";
const std::string k_viewer = "bench-viewer-token";

std::string read_text(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

double load_average() {
  double one = 0;
  if (FILE* f = std::fopen("/proc/loadavg", "r")) {
    if (std::fscanf(f, "%lf", &one) != 1) one = 0;
    std::fclose(f);
  }
  return one;
}

/// laminad as a child process on a config made from config/demo.toml.
class Daemon {
 public:
  Daemon(const std::string& name, const std::vector<std::string>& keys) {
    dir_ = std::filesystem::temp_directory_path() / ("lamina-bench-" + name + "-" + std::to_string(::getpid()));
    std::filesystem::remove_all(dir_);
    std::filesystem::create_directories(dir_);
    std::ofstream(dir_ / "tokens") << "operator " << lamina::protocol::sha256_hex(k_operator) << "\nviewer "
                                   << lamina::protocol::sha256_hex(k_viewer) << "\n";
    std::string command = "python3 '" LAMINA_SOURCE_DIR "/tests/scenarios/e2e_config.py' '" LAMINA_SOURCE_DIR
                          "/config/demo.toml' '" + (dir_ / "lamina.toml").string() + "' 'daemon.listen=\"127.0.0.1:0\"' " +
                          "'daemon.state_dir=\"" + (dir_ / "state").string() + "\"' 'daemon.log_level=\"warn\"' " +
                          "'auth.tokens_file=\"" + (dir_ / "tokens").string() + "\"'";
    for (const auto& key : keys) command += " '" + key + "'";
    if (std::system(command.c_str()) != 0) {
      error = "cannot write the config";
      return;
    }
    const std::string log = (dir_ / "laminad.log").string();
    pid_ = ::fork();
    if (pid_ == 0) {
      const int fd = ::open(log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
      ::dup2(fd, 1);
      ::dup2(fd, 2);
      const std::string config = (dir_ / "lamina.toml").string();
      // info: the "serving the API" line names the port
      ::execl(LAMINA_LAMINAD, LAMINA_LAMINAD, "--config", config.c_str(), "--log-level", "info", nullptr);
      ::_exit(127);
    }
    const std::regex serving("serving the API on http://127\\.0\\.0\\.1:([0-9]+)");
    for (int i = 0; i < 600 && port.empty(); ++i) {
      std::smatch m;
      const std::string text = read_text(log);
      if (std::regex_search(text, m, serving)) port = m[1];
      else std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
    if (port.empty()) error = "laminad did not serve: " + read_text(log).substr(0, 500);
  }
  ~Daemon() {
    if (pid_ > 0) {
      ::kill(pid_, SIGTERM);
      int status = 0;
      ::waitpid(pid_, &status, 0);
    }
    std::error_code ec;
    std::filesystem::remove_all(dir_, ec);
  }

  lamina::protocol::ClientOptions client(const std::string& token = k_operator) const {
    lamina::protocol::ClientOptions options;
    options.endpoint.port = port;
    options.token = token;
    options.timeout = std::chrono::seconds(30);
    return options;
  }
  json status() const {
    const auto reply = lamina::protocol::http_request(client(), "GET", "/api/v1/status");
    return reply.status == 200 ? json::parse(reply.body) : json::object();
  }
  /// kB from /proc/PID/status (VmRSS, VmHWM).
  double proc_mb(const std::string& key) const {
    std::ifstream in("/proc/" + std::to_string(pid_) + "/status");
    std::string line;
    while (std::getline(in, line))
      if (line.rfind(key + ":", 0) == 0) return std::stod(line.substr(key.size() + 1)) / 1024.0;
    return 0;
  }
  double cpu_s() const {
    std::ifstream in("/proc/" + std::to_string(pid_) + "/stat");
    std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    std::istringstream fields(text.substr(text.rfind(')') + 2));
    std::vector<std::string> f((std::istream_iterator<std::string>(fields)), std::istream_iterator<std::string>());
    return f.size() > 12 ? (std::stod(f[11]) + std::stod(f[12])) / static_cast<double>(::sysconf(_SC_CLK_TCK)) : 0;
  }

  /// Starts a scan of `plan` and waits until it is done; its wall seconds, or a negative on failure.
  double scan(const json& plan, std::string& why) const {
    const auto began = Clock::now();
    const auto started = lamina::protocol::http_request(client(), "POST", "/api/v1/scan", plan.dump());
    if (started.status != 202) {
      why = "start: " + std::to_string(started.status) + " " + started.body;
      return -1;
    }
    for (;;) {
      const json s = status();
      const std::string state = s.value("state", "");
      if (state == "done") return std::chrono::duration<double>(Clock::now() - began).count();
      if (state == "fault" || state == "aborted") {
        why = "the scan ended " + state + ": " + s.value("fault_reason", "");
        return -1;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
  }

  std::string port;
  std::string error;

 private:
  std::filesystem::path dir_;
  pid_t pid_ = -1;
};

/// Clients fetching GET `target` as fast as they can, each on a kept-alive connection.
class Fetchers {
 public:
  Fetchers(const std::string& port, int count, std::string target) : target_(std::move(target)) {
    for (int i = 0; i < count; ++i) threads_.emplace_back([this, port] { run(port); });
  }
  ~Fetchers() { stop(); }
  void stop() {
    stop_ = true;
    for (auto& t : threads_)
      if (t.joinable()) t.join();
  }
  std::size_t requests() const { return requests_.load(); }
  std::size_t errors() const { return errors_.load(); }
  /// Latency quantile in ms over every request.
  double quantile_ms(double q) {
    std::lock_guard lock(mutex_);
    if (latencies_us_.empty()) return 0;
    std::sort(latencies_us_.begin(), latencies_us_.end());
    return latencies_us_[static_cast<std::size_t>(q * static_cast<double>(latencies_us_.size() - 1))] / 1000.0;
  }

 private:
  void run(const std::string& port) {
    net::io_context io;
    std::vector<double> mine;
    while (!stop_) {
      try {
        beast::tcp_stream stream(io);
        tcp::resolver resolver(io);
        stream.connect(resolver.resolve("127.0.0.1", port));
        beast::flat_buffer buffer;
        while (!stop_) {
          http::request<http::empty_body> request(http::verb::get, target_, 11);
          request.set(http::field::host, "127.0.0.1");
          request.set(http::field::authorization, "Bearer " + k_viewer);
          const auto began = Clock::now();
          http::write(stream, request);
          http::response_parser<http::string_body> parser;
          parser.body_limit(512 * 1024 * 1024);
          http::read(stream, buffer, parser);
          mine.push_back(std::chrono::duration<double, std::micro>(Clock::now() - began).count());
          ++requests_;
          if (parser.get().result_int() != 200) ++errors_;
          if (!parser.get().keep_alive()) break;
        }
      } catch (const std::exception&) {
        ++errors_;
        std::this_thread::sleep_for(std::chrono::milliseconds(10));
      }
    }
    std::lock_guard lock(mutex_);
    latencies_us_.insert(latencies_us_.end(), mine.begin(), mine.end());
  }

  const std::string target_;
  std::atomic<bool> stop_{false};
  std::atomic<std::size_t> requests_{0}, errors_{0};
  std::mutex mutex_;
  std::vector<double> latencies_us_;
  std::vector<std::thread> threads_;
};

/// WebSocket watchers that read every event and reconnect with ?since=N.
class Watchers {
 public:
  Watchers(const lamina::protocol::ClientOptions& options, int count) {
    for (int i = 0; i < count; ++i) threads_.emplace_back([this, options] { run(options); });
  }
  ~Watchers() {
    stop_ = true;
    for (auto& t : threads_) t.join();
  }
  /// A watcher blocked in a read returns with the next event only: call
  /// this, then make events (start a scan), then destroy.
  void request_stop() { stop_ = true; }
  std::size_t events() const { return events_.load(); }

 private:
  void run(lamina::protocol::ClientOptions options) {
    options.timeout = std::chrono::milliseconds(500);
    std::optional<std::uint64_t> since;
    while (!stop_) {
      try {
        lamina::protocol::EventStream stream(options, since);
        while (!stop_) {
          const json event = json::parse(stream.next());
          if (event.contains("seq")) since = event["seq"].get<std::uint64_t>();
          ++events_;
        }
      } catch (const std::exception&) {  // the read timeout when no event came: reconnect
      }
    }
  }
  std::atomic<bool> stop_{false};
  std::atomic<std::size_t> events_{0};
  std::vector<std::thread> threads_;
};

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0 : v.size() % 2 ? v[v.size() / 2] : 0.5 * (v[v.size() / 2 - 1] + v[v.size() / 2]);
}

void BM_MeshFetchersAndTheScan(benchmark::State& state) {
  const int rounds = static_cast<int>(state.range(0));
  Daemon daemon("fetchers", {"sim.time_scale=20"});
  if (!daemon.error.empty()) return state.SkipWithError(daemon.error.c_str());
  const json plan = {{"levels", 6}, {"adaptive", false}};
  std::vector<double> alone, loaded, ratios;
  double requests = 0, seconds_loaded = 0, errors = 0, p99 = 0, p50 = 0, cpu_alone = 0, cpu_loaded = 0;
  const double load_before = load_average();
  for (auto _ : state) {
    for (int round = 0; round < rounds; ++round) {
      std::string why;
      double cpu = daemon.cpu_s();
      const double quiet = daemon.scan(plan, why);
      if (quiet < 0) return state.SkipWithError(why.c_str());
      cpu_alone += daemon.cpu_s() - cpu;
      Fetchers fetchers(daemon.port, 50, "/api/v1/mesh?format=ply");
      std::this_thread::sleep_for(std::chrono::milliseconds(300));  // all 50 connected and fetching
      cpu = daemon.cpu_s();
      const std::size_t before = fetchers.requests();
      const double busy = daemon.scan(plan, why);
      const std::size_t during = fetchers.requests() - before;
      cpu_loaded += daemon.cpu_s() - cpu;
      fetchers.stop();
      if (busy < 0) return state.SkipWithError(why.c_str());
      alone.push_back(quiet);
      loaded.push_back(busy);
      ratios.push_back(busy / quiet);
      requests += static_cast<double>(during);
      seconds_loaded += busy;
      errors += static_cast<double>(fetchers.errors());
      p99 = std::max(p99, fetchers.quantile_ms(0.99));
      p50 = std::max(p50, fetchers.quantile_ms(0.5));
      std::printf("round %d: alone %.2f s, with 50 mesh fetchers %.2f s (%.0f requests/s): ratio %.3f\n", round + 1,
                  quiet, busy, static_cast<double>(during) / busy, busy / quiet);
      std::fflush(stdout);
    }
  }
  state.counters["slowdown_ratio_median"] = median(ratios);
  state.counters["slowdown_ratio_max"] = *std::max_element(ratios.begin(), ratios.end());
  state.counters["scan_alone_s"] = median(alone);
  state.counters["scan_loaded_s"] = median(loaded);
  state.counters["requests_per_s"] = requests / seconds_loaded;
  state.counters["p50_ms"] = p50;
  state.counters["p99_ms"] = p99;
  state.counters["errors"] = errors;
  state.counters["laminad_cpu_alone_s"] = cpu_alone / rounds;
  state.counters["laminad_cpu_loaded_s"] = cpu_loaded / rounds;
  state.counters["load_before"] = load_before;
  state.counters["load_after"] = load_average();
}
BENCHMARK(BM_MeshFetchersAndTheScan)->Arg(5)->Iterations(1)->Unit(benchmark::kSecond);

/// Viewers holding a WebSocket open and reading every event until stopped.
class Crowd {
 public:
  Crowd(const lamina::protocol::ClientOptions& options, int count) {
    for (int i = 0; i < count; ++i) threads_.emplace_back([this, options] { run(options); });
  }
  ~Crowd() {
    stop_ = true;
    for (auto& t : threads_) t.join();
  }
  int connected() const { return connected_.load(); }
  int refused() const { return refused_.load(); }
  /// As Watchers::request_stop: a read returns with the next event only.
  void request_stop() { stop_ = true; }

 private:
  void run(lamina::protocol::ClientOptions options) {
    options.timeout = std::chrono::milliseconds(300);
    while (!stop_) {
      try {
        lamina::protocol::EventStream stream(options, std::nullopt);
        ++connected_;
        struct Down {
          std::atomic<int>& n;
          ~Down() { --n; }
        } down{connected_};
        while (!stop_) {
          try {
            (void)stream.next();
          } catch (const std::exception&) {
            break;  // read timeout: no event in 300 ms (a paused scan); reconnect
          }
        }
      } catch (const lamina::protocol::UpgradeRefused&) {
        ++refused_;
        std::this_thread::sleep_for(std::chrono::milliseconds(50));
      } catch (const std::exception&) {
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
      }
    }
  }
  std::atomic<bool> stop_{false};
  std::atomic<int> connected_{0}, refused_{0};
  std::vector<std::thread> threads_;
};

void BM_StopUnderAViewerCrowd(benchmark::State& state) {
  const int rounds = static_cast<int>(state.range(0));
  // Every client shares 127.0.0.1: the per-address limit is the viewer budget.
  Daemon daemon("stop", {"sim.time_scale=20", "http.max_connections_per_address=64"});
  if (!daemon.error.empty()) return state.SkipWithError(daemon.error.c_str());
  using ms = std::chrono::duration<double, std::milli>;
  struct Figures {
    std::vector<double> answer_ms, paused_ms, abort_ms;
    int refused = 0;
  } alone, crowd;
  std::string failure;
  // One stop: start, let it scan, stop, wait for "paused", abort, wait for "aborted".
  auto fail = [&](std::string why) {
    failure = std::move(why);
    return false;
  };
  auto one_stop = [&](Figures& into) {
    const auto started = lamina::protocol::http_request(daemon.client(), "POST", "/api/v1/scan", R"({"levels": 40})");
    if (started.status != 202) return fail("start: " + std::to_string(started.status) + " " + started.body);
    for (int i = 0; i < 500 && daemon.status().value("state", "") != "scanning"; ++i)
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    std::this_thread::sleep_for(std::chrono::milliseconds(400));  // mid-level
    const auto began = Clock::now();
    const auto stop = lamina::protocol::http_request(daemon.client(), "POST", "/api/v1/machine/stop");
    into.answer_ms.push_back(ms(Clock::now() - began).count());
    if (stop.status != 200) ++into.refused;
    std::string state_now;
    while ((state_now = daemon.status().value("state", "")) != "paused" && Clock::now() - began < std::chrono::seconds(30))
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    if (state_now != "paused") return fail("the scan did not pause: " + state_now);
    into.paused_ms.push_back(ms(Clock::now() - began).count());
    const auto abort_began = Clock::now();
    const auto aborted = lamina::protocol::http_request(daemon.client(), "POST", "/api/v1/scan/abort");
    into.abort_ms.push_back(ms(Clock::now() - abort_began).count());
    if (aborted.status != 200) ++into.refused;
    for (int i = 0; i < 3000 && daemon.status().value("state", "") != "aborted"; ++i)
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    return true;
  };
  int viewers_connected = 0, viewers_refused = 0;
  for (auto _ : state) {
    for (int round = 0; round < rounds; ++round)
      if (!one_stop(alone)) return state.SkipWithError(failure.c_str());
    {
      Crowd watchers(daemon.client(k_viewer), 48);
      Fetchers fetchers(daemon.port, 16, "/api/v1/mesh?format=ply");
      net::io_context io;
      std::vector<tcp::socket> idle;
      for (int i = 0; i < 64; ++i) {
        idle.emplace_back(io);
        boost::system::error_code ec;
        idle.back().connect(tcp::endpoint(net::ip::make_address("127.0.0.1"),
                                          static_cast<unsigned short>(std::stoi(daemon.port))), ec);
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(1500));  // the crowd is in
      for (int round = 0; round < rounds; ++round) {
        viewers_connected = std::max(viewers_connected, watchers.connected());
        if (!one_stop(crowd)) return state.SkipWithError(failure.c_str());
      }
      viewers_refused = watchers.refused();
      // The watchers' reads return with the next event: a scan makes them.
      watchers.request_stop();
      (void)lamina::protocol::http_request(daemon.client(), "POST", "/api/v1/scan", R"({"levels": 40})");
    }
    (void)lamina::protocol::http_request(daemon.client(), "POST", "/api/v1/scan/abort");
  }
  auto worst = [](const std::vector<double>& v) { return *std::max_element(v.begin(), v.end()); };
  std::printf("stop answered: alone median %.1f ms (worst %.1f), crowd median %.1f ms (worst %.1f)\n",
              median(alone.answer_ms), worst(alone.answer_ms), median(crowd.answer_ms), worst(crowd.answer_ms));
  state.counters["stop_answer_ms_alone"] = median(alone.answer_ms);
  state.counters["stop_answer_ms_crowd"] = median(crowd.answer_ms);
  state.counters["stop_answer_ms_crowd_worst"] = worst(crowd.answer_ms);
  state.counters["paused_ms_alone"] = median(alone.paused_ms);
  state.counters["paused_ms_crowd"] = median(crowd.paused_ms);
  state.counters["paused_ms_crowd_worst"] = worst(crowd.paused_ms);
  state.counters["abort_answer_ms_alone"] = median(alone.abort_ms);
  state.counters["abort_answer_ms_crowd"] = median(crowd.abort_ms);
  state.counters["operator_refused"] = alone.refused + crowd.refused;
  state.counters["viewer_ws_connected_max"] = viewers_connected;
  state.counters["viewer_ws_refused"] = viewers_refused;
  state.counters["load"] = load_average();
}
BENCHMARK(BM_StopUnderAViewerCrowd)->Arg(5)->Iterations(1)->Unit(benchmark::kSecond);

void BM_SoakScans(benchmark::State& state) {
  const int scans = static_cast<int>(state.range(0));
  Daemon daemon("soak", {"sim.time_scale=0"});
  if (!daemon.error.empty()) return state.SkipWithError(daemon.error.c_str());
  const json plan = {{"levels", 8}};
  std::vector<double> rss;
  double events = 0, fetches = 0;
  for (auto _ : state) {
    Watchers watchers(daemon.client(k_viewer), 4);
    Fetchers meshes(daemon.port, 2, "/api/v1/mesh?format=ply");
    Fetchers status(daemon.port, 1, "/api/v1/status");
    for (int i = 0; i < scans; ++i) {
      std::string why;
      if (daemon.scan(plan, why) < 0) return state.SkipWithError(why.c_str());
      rss.push_back(daemon.proc_mb("VmRSS"));
      if ((i + 1) % 10 == 0) {
        std::printf("scan %d: RSS %.1f MB\n", i + 1, rss.back());
        std::fflush(stdout);
      }
    }
    events = static_cast<double>(watchers.events());
    fetches = static_cast<double>(meshes.requests() + status.requests());
    // The watchers' reads return with the next event: a scan makes them.
    watchers.request_stop();
    std::string why;
    (void)daemon.scan(plan, why);
  }
  // Growth per scan over scans 10..N: a least-squares slope (the first
  // scans fill caches and arenas).
  const std::size_t from = std::min<std::size_t>(9, rss.size() - 1);
  double sx = 0, sy = 0, sxx = 0, sxy = 0, n = 0;
  for (std::size_t i = from; i < rss.size(); ++i, ++n) {
    const double x = static_cast<double>(i);
    sx += x, sy += rss[i], sxx += x * x, sxy += x * rss[i];
  }
  const double slope = n > 1 ? (n * sxy - sx * sy) / (n * sxx - sx * sx) : 0;
  state.counters["scans"] = static_cast<double>(rss.size());
  state.counters["rss_first_mb"] = rss.front();
  state.counters["rss_10th_mb"] = rss[from];
  state.counters["rss_last_mb"] = rss.back();
  state.counters["growth_per_scan_mb"] = slope;
  state.counters["peak_rss_mb"] = daemon.proc_mb("VmHWM");
  state.counters["events_watched"] = events;
  state.counters["requests"] = fetches;
  state.counters["load"] = load_average();
}
BENCHMARK(BM_SoakScans)->Arg(100)->Iterations(1)->Unit(benchmark::kSecond);

}  // namespace
