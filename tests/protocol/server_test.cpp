// The real Server on 127.0.0.1 (ephemeral port) with the fake service, driven
// by our client and by raw sockets for the abuse cases.
#include "protocol/server.hpp"

#include <atomic>
#include <chrono>
#include <thread>

#include <boost/asio/connect.hpp>
#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/read.hpp>
#include <boost/asio/write.hpp>
#include <gtest/gtest.h>

#include "protocol/client.hpp"
#include "protocol/sha256.hpp"
#include "protocol/tokens.hpp"
#include "tests/protocol/fake_scan_service.hpp"

namespace lamina::protocol {
namespace {

namespace net = boost::asio;
using tcp = net::ip::tcp;
using nlohmann::json;
using namespace std::chrono_literals;

ServerOptions test_options() {
  ServerOptions options;
  options.port = 0;
  options.header_timeout = 400ms;
  options.idle_timeout = 400ms;
  options.body_timeout = 400ms;
  options.max_body_bytes = 4096;
  options.max_header_bytes = 2048;
  return options;
}

class ServerTest : public ::testing::Test {
 protected:
  void start(ServerOptions options = test_options(), EventHubOptions hub_options = {},
             testing::FakeScanOptions scan = {.run_scans = false}) {
    hub_ = std::make_shared<EventHub>(hub_options);
    service_ = std::make_shared<testing::FakeScanService>(hub_, std::move(scan));
    auto tokens = std::make_shared<const TokenStore>(
        TokenStore::parse("viewer " + sha256_hex("v-token") + "\noperator " + sha256_hex("o-token") + "\n"));
    server_ = std::make_unique<Server>(io_, options, service_, tokens, hub_, nullptr);
    server_->start();
    for (int i = 0; i < 2; ++i) threads_.emplace_back([this] { io_.run(); });
    client_.endpoint.port = std::to_string(server_->port());
    client_.token = "o-token";
  }

  void TearDown() override {
    if (server_) server_->stop();
    work_.reset();
    // Let the closes run, then stop.
    std::this_thread::sleep_for(20ms);
    io_.stop();
    for (auto& thread : threads_) thread.join();
    server_.reset();
  }

  /// A raw connection to the server.
  tcp::socket connect_raw() {
    tcp::socket socket(raw_io_);
    socket.connect(tcp::endpoint(net::ip::make_address("127.0.0.1"), server_->port()));
    return socket;
  }

  /// Reads until the peer closes (or `limit` passes); returns what came.
  static std::string read_until_closed(tcp::socket& socket) {
    std::string out;
    char buffer[4096];
    boost::system::error_code ec;
    for (;;) {
      const std::size_t n = socket.read_some(net::buffer(buffer), ec);
      out.append(buffer, n);
      if (ec) return out;
    }
  }

  /// Sends `request` on a fresh connection, then reads until the server closes.
  std::string exchange(const std::string& request) {
    tcp::socket socket = connect_raw();
    boost::system::error_code ec;
    net::write(socket, net::buffer(request), ec);
    return read_until_closed(socket);
  }

  bool server_still_serves() {
    try {
      return http_request(client_, "GET", "/api/v1/status").status == 200;
    } catch (const ClientError&) {
      return false;
    }
  }

  net::io_context io_;
  net::executor_work_guard<net::io_context::executor_type> work_ = net::make_work_guard(io_);
  net::io_context raw_io_;
  std::vector<std::thread> threads_;
  std::shared_ptr<EventHub> hub_;
  std::shared_ptr<testing::FakeScanService> service_;
  std::unique_ptr<Server> server_;
  ClientOptions client_;
};

TEST_F(ServerTest, ServesJsonWithRolesOverTcp) {
  start();
  EXPECT_EQ(http_request(client_, "GET", "/api/v1/status").status, 200);
  ClientOptions viewer = client_;
  viewer.token = "v-token";
  EXPECT_EQ(http_request(viewer, "POST", "/api/v1/scan").status, 403);
  ClientOptions nobody = client_;
  nobody.token.clear();
  const HttpReply refused = http_request(nobody, "GET", "/api/v1/levels");
  EXPECT_EQ(refused.status, 401);
  EXPECT_EQ(json::parse(refused.body)["error"], "unauthorized");
  const HttpReply started = http_request(client_, "POST", "/api/v1/scan", R"({"levels": 12})");
  EXPECT_EQ(started.status, 202);
  EXPECT_EQ(json::parse(http_request(viewer, "GET", "/api/v1/status").body)["levels_planned"], 12);
  EXPECT_EQ(http_request(client_, "POST", "/api/v1/scan").status, 409);
}

TEST_F(ServerTest, KeepAliveServesSeveralRequestsOnOneConnection) {
  start();
  tcp::socket socket = connect_raw();
  const std::string request = "GET /api/v1/status HTTP/1.1\r\nHost: x\r\nAuthorization: Bearer v-token\r\n\r\n";
  net::write(socket, net::buffer(request + request + "GET /api/v1/status HTTP/1.1\r\nHost: x\r\nConnection: close\r\n"
                                 "Authorization: Bearer v-token\r\n\r\n"));
  const std::string replies = read_until_closed(socket);
  std::size_t count = 0;
  for (std::size_t at = replies.find("HTTP/1.1 200"); at != std::string::npos; at = replies.find("HTTP/1.1 200", at + 1))
    ++count;
  EXPECT_EQ(count, 3u) << replies;
}

TEST_F(ServerTest, MeshCarriesRevisionAndEtagAndAnswers304) {
  start();
  service_->set_mesh_triangles(5000);
  const HttpReply mesh = http_request(client_, "GET", "/api/v1/mesh?format=stl");
  ASSERT_EQ(mesh.status, 200);
  EXPECT_EQ(mesh.body.size(), 84u + 50u * 5000u);
  EXPECT_EQ(mesh.header("content-type"), "model/stl");
  EXPECT_EQ(mesh.header("x-lamina-revision"), "1");
  const HttpReply again = http_request(client_, "GET", "/api/v1/mesh?format=stl", {}, {{"If-None-Match", mesh.header("etag")}});
  EXPECT_EQ(again.status, 304);
  EXPECT_TRUE(again.body.empty());
  EXPECT_EQ(service_->mesh_encodings(), 1u) << "a 304 must not encode the mesh";
}

TEST_F(ServerTest, MalformedAndOversizedRequestsAreRefusedAndOthersStillServed) {
  start();
  {
    tcp::socket socket = connect_raw();
    net::write(socket, net::buffer(std::string("BLAH\x01 / HTTP/9\r\n\r\n")));
    EXPECT_EQ(read_until_closed(socket).rfind("HTTP/1.1 400", 0), 0u);
  }
  {
    tcp::socket socket = connect_raw();
    net::write(socket, net::buffer("GET /api/v1/status HTTP/1.1\r\nX-Big: " + std::string(4000, 'a') + "\r\n\r\n"));
    EXPECT_EQ(read_until_closed(socket).rfind("HTTP/1.1 431", 0), 0u);
  }
  {
    const HttpReply reply = http_request(client_, "POST", "/api/v1/scan", "{\"levels\": 3, \"pad\": \"" + std::string(10'000, ' ') + "\"}");
    EXPECT_EQ(reply.status, 413);
    EXPECT_EQ(json::parse(reply.body)["field"], "body");
  }
  {
    // Chunked, so the size is only known while reading.
    tcp::socket socket = connect_raw();
    std::string chunked = "POST /api/v1/scan HTTP/1.1\r\nHost: x\r\nAuthorization: Bearer o-token\r\n"
                          "Transfer-Encoding: chunked\r\n\r\n";
    for (int i = 0; i < 10; ++i) chunked += "3e8\r\n" + std::string(1000, ' ') + "\r\n";
    chunked += "0\r\n\r\n";
    net::write(socket, net::buffer(chunked));
    EXPECT_EQ(read_until_closed(socket).rfind("HTTP/1.1 413", 0), 0u);
  }
  EXPECT_EQ(service_->calls("start_scan"), 0);
  EXPECT_TRUE(server_still_serves());
}

TEST_F(ServerTest, AClientTricklingItsHeaderIsClosedAtTheHeaderDeadline) {
  start();
  tcp::socket slow = connect_raw();
  const std::string request = "GET /api/v1/status HTTP/1.1\r\nHost: localhost\r\nAuthorization: Bearer v-token\r\n\r\n";
  const auto began = std::chrono::steady_clock::now();
  boost::system::error_code ec;
  std::size_t sent = 0;
  // A byte every 50 ms: never idle for long, but never done before the 400 ms deadline.
  while (!ec && sent < request.size() && std::chrono::steady_clock::now() - began < 5s) {
    net::write(slow, net::buffer(request.data() + sent, 1), ec);
    ++sent;
    EXPECT_TRUE(sent > 4 || server_still_serves());
    std::this_thread::sleep_for(50ms);
    if (slow.available(ec) > 0 || ec) break;
    // Peek for a close: a non-blocking read.
    slow.non_blocking(true);
    char byte;
    slow.read_some(net::buffer(&byte, 1), ec);
    if (ec == net::error::would_block) ec.clear();
    slow.non_blocking(false);
  }
  EXPECT_TRUE(ec) << "still open after " << sent << " bytes";
  EXPECT_LT(sent, request.size()) << "the trickling client got its whole request in";
  EXPECT_LT(std::chrono::steady_clock::now() - began, 3s);
  EXPECT_TRUE(server_still_serves());
}

TEST_F(ServerTest, AnIdleKeepAliveConnectionIsClosed) {
  start();
  tcp::socket socket = connect_raw();
  net::write(socket, net::buffer(std::string("GET /api/v1/status HTTP/1.1\r\nHost: x\r\nAuthorization: Bearer v-token\r\n\r\n")));
  const auto began = std::chrono::steady_clock::now();
  const std::string got = read_until_closed(socket);  // the reply, then the close at the idle deadline
  EXPECT_EQ(got.rfind("HTTP/1.1 200", 0), 0u);
  EXPECT_GE(std::chrono::steady_clock::now() - began, 300ms);
  EXPECT_LT(std::chrono::steady_clock::now() - began, 3s);
}

/// Opens a connection and has one request served on it, kept alive.
tcp::socket held_connection(net::io_context& io, std::uint16_t port, const std::string& token, std::string& first_line) {
  tcp::socket socket(io);
  socket.connect(tcp::endpoint(net::ip::make_address("127.0.0.1"), port));
  net::write(socket, net::buffer("GET /api/v1/status HTTP/1.1\r\nHost: x\r\nAuthorization: Bearer " + token + "\r\n\r\n"));
  std::string reply;
  char buffer[4096];
  boost::system::error_code ec;
  while (reply.find("\r\n\r\n") == std::string::npos && !ec) reply.append(buffer, socket.read_some(net::buffer(buffer), ec));
  first_line = reply.substr(0, reply.find("\r\n"));
  return socket;
}

TEST_F(ServerTest, BeyondTheViewerBudgetAViewerGets503AndTheOperatorIsServed) {
  ServerOptions options = test_options();
  options.max_connections = 4;
  options.idle_timeout = 10s;
  start(options);
  std::vector<tcp::socket> held;
  for (int i = 0; i < 4; ++i) {
    std::string line;
    held.push_back(held_connection(raw_io_, server_->port(), "v-token", line));
    ASSERT_EQ(line, "HTTP/1.1 200 OK") << "viewer " << i;
  }
  ClientOptions viewer = client_;
  viewer.token = "v-token";
  const HttpReply busy = http_request(viewer, "GET", "/api/v1/status");
  EXPECT_EQ(busy.status, 503);
  EXPECT_EQ(busy.header("retry-after"), "1");
  EXPECT_NE(json::parse(busy.body)["message"].get<std::string>().find("viewer"), std::string::npos) << busy.body;
  EXPECT_EQ(http_request(client_, "GET", "/api/v1/status").status, 200) << "the operator was refused";
  held.clear();
  for (int i = 0; i < 100 && server_->connection_count() > 0; ++i) std::this_thread::sleep_for(10ms);
  EXPECT_EQ(http_request(viewer, "GET", "/api/v1/status").status, 200);
}

TEST_F(ServerTest, TheOperatorsHaveABudgetOfTheirOwn) {
  ServerOptions options = test_options();
  options.max_operator_connections = 2;
  options.idle_timeout = 10s;
  start(options);
  std::vector<tcp::socket> held;
  for (int i = 0; i < 2; ++i) {
    std::string line;
    held.push_back(held_connection(raw_io_, server_->port(), "o-token", line));
    ASSERT_EQ(line, "HTTP/1.1 200 OK");
  }
  EXPECT_EQ(http_request(client_, "GET", "/api/v1/status").status, 503);
  ClientOptions viewer = client_;
  viewer.token = "v-token";
  EXPECT_EQ(http_request(viewer, "GET", "/api/v1/status").status, 200) << "operators took a viewer's place";
}

TEST_F(ServerTest, OneAddressCannotTakeEveryViewerPlace) {
  ServerOptions options = test_options();
  options.max_connections = 16;
  options.max_connections_per_address = 3;
  options.idle_timeout = 10s;
  start(options);
  std::vector<tcp::socket> held;
  for (int i = 0; i < 3; ++i) {
    std::string line;
    held.push_back(held_connection(raw_io_, server_->port(), "v-token", line));
    ASSERT_EQ(line, "HTTP/1.1 200 OK");
  }
  ClientOptions viewer = client_;
  viewer.token = "v-token";
  const HttpReply refused = http_request(viewer, "GET", "/api/v1/status");
  EXPECT_EQ(refused.status, 503) << "a 4th viewer from 127.0.0.1 over max_connections_per_address = 3";
  EXPECT_EQ(http_request(client_, "GET", "/api/v1/status").status, 200) << "operators are not held to it";
  // Strangers from the address push out its own oldest stranger, not a viewer.
  std::vector<tcp::socket> idle;
  for (int i = 0; i < 4; ++i) idle.push_back(connect_raw());
  std::this_thread::sleep_for(100ms);
  boost::system::error_code ec;
  net::write(held[0], net::buffer(std::string("GET /api/v1/status HTTP/1.1\r\nHost: x\r\nAuthorization: Bearer v-token\r\n\r\n")), ec);
  char buffer[256];
  const std::size_t n = held[0].read_some(net::buffer(buffer), ec);
  EXPECT_EQ(std::string(buffer, n).rfind("HTTP/1.1 200", 0), 0u) << "a held viewer lost its connection to strangers";
}

TEST_F(ServerTest, SixtyFourViewerWebSocketsDoNotLockOutTheOperatorsStop) {
  ServerOptions options = test_options();
  options.max_connections = 64;  // the config's default
  options.max_connections_per_address = 100;  // all from 127.0.0.1: the viewer budget is what they fill
  start(options);
  ASSERT_EQ(http_request(client_, "POST", "/api/v1/scan").status, 202);
  ClientOptions viewer = client_;
  viewer.token = "v-token";
  std::vector<std::unique_ptr<EventStream>> watchers;
  for (int i = 0; i < 64; ++i) watchers.push_back(std::make_unique<EventStream>(viewer, std::nullopt));
  for (int i = 0; i < 300 && hub_->subscriber_count() < 64; ++i) std::this_thread::sleep_for(10ms);
  ASSERT_EQ(hub_->subscriber_count(), 64u);
  try {
    EventStream extra(viewer, std::nullopt);
    ADD_FAILURE() << "a 65th viewer WebSocket was accepted";
  } catch (const UpgradeRefused& refused) {
    EXPECT_EQ(refused.status(), 503);
  }
  EXPECT_EQ(http_request(client_, "GET", "/api/v1/status").status, 200);
  EXPECT_EQ(http_request(client_, "POST", "/api/v1/scan/pause").status, 200);
  EXPECT_EQ(http_request(client_, "POST", "/api/v1/machine/stop").status, 200);
  EXPECT_EQ(http_request(client_, "POST", "/api/v1/scan/abort").status, 200);
  EXPECT_EQ(hub_->subscriber_count(), 64u) << "the operator's calls cost a viewer its stream";
}

TEST_F(ServerTest, IdleConnectionsWithoutATokenLockOutNoOne) {
  ServerOptions options = test_options();
  options.max_connections = 64;
  options.header_timeout = 10s;  // the deadline does not free them within this test
  start(options);
  std::vector<tcp::socket> idle;
  for (int i = 0; i < 160; ++i) idle.push_back(connect_raw());
  std::this_thread::sleep_for(200ms);
  ClientOptions viewer = client_;
  viewer.token = "v-token";
  for (int round = 0; round < 3; ++round) {
    const auto began = std::chrono::steady_clock::now();
    EXPECT_EQ(http_request(client_, "GET", "/api/v1/status").status, 200) << "operator, round " << round;
    EXPECT_EQ(http_request(client_, "POST", "/api/v1/machine/stop").status, 200) << "operator, round " << round;
    EXPECT_EQ(http_request(viewer, "GET", "/api/v1/status").status, 200) << "viewer, round " << round;
    EXPECT_LT(std::chrono::steady_clock::now() - began, 2s);
    for (int i = 0; i < 40; ++i) idle.push_back(connect_raw());  // more keep coming
  }
  EXPECT_LE(server_->connection_count(), options.max_unauthenticated_connections + 1);
}

/// A slowloris that reconnects: `count` connections, each sending one byte of
/// a never-ending request header per second, each reopened when the server
/// closes it.
class Slowloris {
 public:
  Slowloris(std::uint16_t port, int count) : port_(port), count_(count) {
    thread_ = std::thread([this] { run(); });
  }
  ~Slowloris() {
    stop_ = true;
    thread_.join();
  }
  int reconnects() const { return reconnects_.load(); }

 private:
  void run() {
    net::io_context io;
    const std::string header = "GET /api/v1/status HTTP/1.1\r\nHost: x\r\nX-Pad: " + std::string(4000, 'a');
    std::vector<std::optional<tcp::socket>> sockets(static_cast<std::size_t>(count_));
    std::vector<std::size_t> sent(sockets.size(), 0);
    auto tick = std::chrono::steady_clock::now();
    while (!stop_) {
      const bool send_now = std::chrono::steady_clock::now() >= tick;
      if (send_now) tick += 1s;
      for (std::size_t i = 0; i < sockets.size() && !stop_; ++i) {
        boost::system::error_code ec;
        auto& socket = sockets[i];
        if (socket) {  // closed by the server?
          socket->non_blocking(true);
          char byte;
          socket->read_some(net::buffer(&byte, 1), ec);
          if (ec != net::error::would_block) socket.reset();
          ec.clear();
        }
        if (!socket) {
          socket.emplace(io);
          socket->connect(tcp::endpoint(net::ip::make_address("127.0.0.1"), port_), ec);
          if (ec) {
            socket.reset();
            continue;
          }
          sent[i] = 0;
          ++reconnects_;
        }
        if (send_now || sent[i] == 0) {
          socket->non_blocking(false);
          net::write(*socket, net::buffer(header.data() + sent[i] % header.size(), 1), ec);
          if (ec) socket.reset();
          else ++sent[i];
        }
      }
      std::this_thread::sleep_for(100ms);
    }
  }

  const std::uint16_t port_;
  const int count_;
  std::atomic<bool> stop_{false};
  std::atomic<int> reconnects_{0};
  std::thread thread_;
};

TEST_F(ServerTest, AReconnectingSlowlorisLocksOutNoOne) {
  ServerOptions options = test_options();
  options.max_connections = 64;
  options.header_timeout = 10s;
  start(options);
  Slowloris attack(server_->port(), 200);
  std::this_thread::sleep_for(1500ms);  // the attack is in full swing
  ClientOptions quick = client_;
  quick.timeout = 2s;
  int asked = 0, answered = 0;
  std::string failures;
  auto slowest = std::chrono::steady_clock::duration::zero();
  const auto until = std::chrono::steady_clock::now() + 6s;
  while (std::chrono::steady_clock::now() < until) {
    const auto began = std::chrono::steady_clock::now();
    ++asked;
    try {
      const int status = http_request(quick, "GET", "/api/v1/status").status;
      if (status == 200) ++answered;
      else failures += " HTTP " + std::to_string(status) + ";";
    } catch (const ClientError& e) {
      failures += std::string(" ") + e.what() + ";";
    }
    slowest = std::max(slowest, std::chrono::steady_clock::now() - began);
    std::this_thread::sleep_for(100ms);
  }
  EXPECT_EQ(answered, asked) << "the slowloris reconnected " << attack.reconnects() << " times;" << failures;
  EXPECT_LT(slowest, 1s);
  EXPECT_GT(attack.reconnects(), 200) << "the attack never had its connections closed: it did not push";
  EXPECT_EQ(http_request(client_, "POST", "/api/v1/machine/stop").status, 200);
}

class OversizedFieldTest : public ServerTest, public ::testing::WithParamInterface<std::uint32_t> {};

// Beast keeps a field's length in 16 bits: a longer one threw
// std::length_error from inside the read handler and ended the process.
// Outside /api/ no token is needed. With a small header limit the session's
// bounded buffer refuses it; with a large one, the parser's own check.
TEST_P(OversizedFieldTest, IsRefusedAndTheServerLives) {
  const std::string pad(70'000, 'a');
  ServerOptions options = test_options();
  options.max_header_bytes = GetParam();
  options.max_body_bytes = 1 << 20;
  start(options);
  const std::string trailer = exchange("POST /x HTTP/1.1\r\nHost: x\r\nTransfer-Encoding: chunked\r\n\r\n"
                                       "5\r\nhello\r\n0\r\nX-Pad: " + pad + "\r\n\r\n");
  EXPECT_EQ(trailer.rfind("HTTP/1.1 431", 0), 0u) << trailer.substr(0, 200);
  const std::string field = exchange("GET / HTTP/1.1\r\nHost: x\r\nX-Pad: " + pad + "\r\n\r\n");
  EXPECT_EQ(field.rfind("HTTP/1.1 431", 0), 0u) << field.substr(0, 200);
  const std::string upgrade = exchange("GET /api/v1/events HTTP/1.1\r\nHost: x\r\nUpgrade: websocket\r\n"
                                       "Connection: Upgrade\r\nSec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n"
                                       "Sec-WebSocket-Version: 13\r\nSec-WebSocket-Protocol: " + pad + "\r\n\r\n");
  EXPECT_EQ(upgrade.rfind("HTTP/1.1 431", 0), 0u) << upgrade.substr(0, 200);
  EXPECT_TRUE(server_still_serves());
}
INSTANTIATE_TEST_SUITE_P(HeaderLimits, OversizedFieldTest, ::testing::Values(2048u, 256u * 1024u));

TEST_F(ServerTest, TheTrailerIsHeldToTheHeaderLimit) {
  ServerOptions options = test_options();
  options.max_header_bytes = 16 * 1024;  // the config's default
  start(options);
  const auto post = [&](int fields) {
    std::string request = "POST /api/v1/scan HTTP/1.1\r\nHost: x\r\nAuthorization: Bearer o-token\r\n"
                          "Transfer-Encoding: chunked\r\nConnection: close\r\n\r\n"
                          "e\r\n{\"levels\": 12}\r\n0\r\n";
    for (int i = 0; i < fields; ++i) request += "X-Trailer-" + std::to_string(i) + ": " + std::string(1000, 'b') + "\r\n";
    return exchange(request + "\r\n");
  };
  const std::string big = post(40);  // 40 kB of trailer
  EXPECT_EQ(big.rfind("HTTP/1.1 431", 0), 0u) << big.substr(0, 200);
  EXPECT_EQ(service_->calls("start_scan"), 0);
  const std::string small = post(8);  // 8 kB: a trailer is allowed
  EXPECT_EQ(small.rfind("HTTP/1.1 202", 0), 0u) << small.substr(0, 200);
  EXPECT_EQ(service_->calls("start_scan"), 1);
}

TEST_F(ServerTest, ChunkedIsTheOnlyTransferCoding) {
  start();
  for (const std::string coding : {"xchunked", "gzip, chunked", "chunked, gzip", "identity"}) {
    const std::string reply = exchange("POST /api/v1/scan HTTP/1.1\r\nHost: x\r\nAuthorization: Bearer o-token\r\n"
                                       "Transfer-Encoding: " + coding + "\r\n\r\ne\r\n{\"levels\": 12}\r\n0\r\n\r\n");
    EXPECT_EQ(reply.rfind("HTTP/1.1 400", 0), 0u) << coding << ": " << reply.substr(0, 200);
    EXPECT_NE(reply.find("Transfer-Encoding"), std::string::npos) << reply;
  }
  EXPECT_EQ(service_->calls("start_scan"), 0);
  const std::string chunked = exchange("POST /api/v1/scan HTTP/1.1\r\nHost: x\r\nAuthorization: Bearer o-token\r\n"
                                       "Transfer-Encoding: Chunked\r\nConnection: close\r\n\r\n"
                                       "e\r\n{\"levels\": 12}\r\n0\r\n\r\n");
  EXPECT_EQ(chunked.rfind("HTTP/1.1 202", 0), 0u) << chunked.substr(0, 200);
}

TEST_F(ServerTest, AHugeUnknownKeyIsNotEchoedWhole) {
  ServerOptions options = test_options();
  options.max_body_bytes = 2 << 20;
  // A plan's keys are the daemon's [scan] reader's to refuse (issue 18): one
  // that names the key it does not know, as that reader does.
  testing::FakeScanOptions scan{.run_scans = false};
  scan.plan_reader = [](const ScanPlan& configured, const PlanRequest& plan) -> Result<ScanPlan> {
    for (const auto& [key, value] : plan.fields.items())
      if (key != "z_min" && key != "z_max" && key != "levels" && key != "spacing")
        return ServiceError{ServiceErrorKind::invalid_argument, "unknown key " + key, key};
    return testing::take_plan_fields(configured, plan);
  };
  start(options, {}, std::move(scan));
  const std::string key(1'000'000, 'k');
  for (const std::string path : {"/api/v1/scan", "/api/v1/scan/abort"}) {
    const HttpReply reply = http_request(client_, "POST", path, "{\"" + key + "\": 1}");
    EXPECT_EQ(reply.status, 400) << path;
    EXPECT_LT(reply.body.size(), 1000u) << path;
    const json body = json::parse(reply.body);
    EXPECT_EQ(body["field"].get<std::string>().rfind(std::string(64, 'k') + "... (1000000 bytes)", 0), 0u) << reply.body;
  }
}

TEST_F(ServerTest, TwoHundredConnectionsAtOnceAreAllServed) {
  ServerOptions options = test_options();
  options.header_timeout = 20s;
  // 200 clients that connect first and send later are 200 strangers at
  // once: a budget that holds them all (the default closes the oldest).
  options.max_unauthenticated_connections = 256;
  options.max_connections_per_address = 256;
  options.max_connections = 256;
  start(options);
  std::vector<tcp::socket> sockets;
  for (int i = 0; i < 200; ++i) sockets.push_back(connect_raw());
  const std::string request =
      "GET /api/v1/status HTTP/1.1\r\nHost: x\r\nConnection: close\r\nAuthorization: Bearer v-token\r\n\r\n";
  for (auto& socket : sockets) net::write(socket, net::buffer(request));
  int ok = 0;
  for (auto& socket : sockets) ok += read_until_closed(socket).rfind("HTTP/1.1 200", 0) == 0 ? 1 : 0;
  EXPECT_EQ(ok, 200);
}

TEST_F(ServerTest, EventsCarrySequenceNumbersAndReconnectingWithSinceReplays) {
  start();
  std::uint64_t last_seen = 0;
  {
    EventStream stream(client_, std::nullopt);
    for (int i = 0; i < 50 && hub_->subscriber_count() == 0; ++i) std::this_thread::sleep_for(10ms);
    hub_->publish(EventType::level_started, {{"level", 0}, {"z", 1.0}});
    hub_->publish(EventType::level_done, {{"level", 0}, {"z", 1.0}, {"hits", 40}});
    const json first = json::parse(stream.next());
    const json second = json::parse(stream.next());
    EXPECT_EQ(first["type"], "level_started");
    EXPECT_EQ(second["type"], "level_done");
    EXPECT_EQ(second["seq"].get<std::uint64_t>(), first["seq"].get<std::uint64_t>() + 1);
    last_seen = second["seq"];
    stream.close();
  }
  hub_->publish(EventType::slab, {{"lower", 0}, {"upper", 1}, {"transition", "tube"}});
  hub_->publish(EventType::warning, {{"message", "noisy"}});
  EventStream again(client_, last_seen);
  const json missed1 = json::parse(again.next());
  const json missed2 = json::parse(again.next());
  EXPECT_EQ(missed1["type"], "slab");
  EXPECT_EQ(missed1["seq"], last_seen + 1);
  EXPECT_EQ(missed2["type"], "warning");
  hub_->publish(EventType::fault, {{"reason", "probe lost"}});
  EXPECT_EQ(json::parse(again.next())["type"], "fault");
}

TEST_F(ServerTest, ReconnectingAfterTheHistoryMovedOnGetsResync) {
  start(test_options(), EventHubOptions{.history_events = 8});
  for (int i = 0; i < 30; ++i) hub_->publish(EventType::level_done, {{"level", i}});
  EventStream stream(client_, 3);
  const json event = json::parse(stream.next());
  EXPECT_EQ(event["type"], "resync");
  EXPECT_EQ(event["latest"], 30);
}

TEST_F(ServerTest, EventStreamNeedsAToken) {
  start();
  ClientOptions nobody = client_;
  nobody.token = "stolen?";
  try {
    EventStream stream(nobody, std::nullopt);
    FAIL() << "upgrade accepted without a valid token";
  } catch (const UpgradeRefused& refused) {
    EXPECT_EQ(refused.status(), 401);
  }
  tcp::socket socket = connect_raw();
  net::write(socket, net::buffer(std::string("GET /api/v1/events?since=abc HTTP/1.1\r\nHost: x\r\nUpgrade: websocket\r\n"
                                             "Connection: Upgrade\r\nSec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n"
                                             "Sec-WebSocket-Version: 13\r\nAuthorization: Bearer v-token\r\n\r\n")));
  EXPECT_EQ(read_until_closed(socket).rfind("HTTP/1.1 400", 0), 0u);
}

TEST_F(ServerTest, ASlowEventClientIsDroppedWithoutHoldingThePublisherBack) {
  ServerOptions options = test_options();
  options.ws_queue_events = 16;
  start(options);
  EventStream stalled(client_, std::nullopt);  // never reads
  for (int i = 0; i < 50 && hub_->subscriber_count() < 1; ++i) std::this_thread::sleep_for(10ms);
  ASSERT_EQ(hub_->subscriber_count(), 1u);
  const std::string padding(32 * 1024, 'x');
  // 32 MiB in total: far more than the socket buffers hold. publish() must
  // return every time; the stalled client's queue overflows and it is dropped.
  for (int i = 0; i < 1000; ++i) hub_->publish(EventType::warning, {{"message", padding}});
  for (int i = 0; i < 300 && hub_->subscriber_count() > 0; ++i) std::this_thread::sleep_for(10ms);
  EXPECT_EQ(hub_->subscriber_count(), 0u) << "the stalled client was not dropped";
  // A healthy client connecting now works as usual.
  EventStream healthy(client_, hub_->latest_seq());
  hub_->publish(EventType::state, {{"state", "done"}});
  EXPECT_EQ(json::parse(healthy.next())["type"], "state");
  EXPECT_TRUE(server_still_serves());
}

TEST_F(ServerTest, StopClosesEverySession) {
  ServerOptions options = test_options();
  options.header_timeout = 10s;
  start(options);
  tcp::socket idle = connect_raw();
  EventStream stream(client_, std::nullopt);
  // The upgraded HTTP session may still be counted for a moment after the 101.
  for (int i = 0; i < 100 && server_->connection_count() != 2; ++i) std::this_thread::sleep_for(10ms);
  EXPECT_EQ(server_->connection_count(), 2u);
  server_->stop();
  EXPECT_THROW(stream.next(), ClientError);
  for (int i = 0; i < 100 && server_->connection_count() > 0; ++i) std::this_thread::sleep_for(10ms);
  EXPECT_EQ(server_->connection_count(), 0u);
}

}  // namespace
}  // namespace lamina::protocol
