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
  void start(ServerOptions options = test_options(), EventHubOptions hub_options = {}) {
    hub_ = std::make_shared<EventHub>(hub_options);
    service_ = std::make_shared<testing::FakeScanService>(hub_, testing::FakeScanOptions{.run_scans = false});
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

TEST_F(ServerTest, BeyondTheConnectionCapNewClientsGet503UntilOthersLeave) {
  ServerOptions options = test_options();
  options.max_connections = 4;
  options.header_timeout = 10s;
  start(options);
  std::vector<tcp::socket> idle;
  for (int i = 0; i < 4; ++i) idle.push_back(connect_raw());
  for (int i = 0; i < 100 && server_->connection_count() < 4; ++i) std::this_thread::sleep_for(10ms);
  ASSERT_EQ(server_->connection_count(), 4u);
  const HttpReply busy = http_request(client_, "GET", "/api/v1/status");
  EXPECT_EQ(busy.status, 503);
  idle.clear();
  for (int i = 0; i < 100 && server_->connection_count() > 0; ++i) std::this_thread::sleep_for(10ms);
  EXPECT_TRUE(server_still_serves());
}

TEST_F(ServerTest, TwoHundredConnectionsAtOnceAreAllServed) {
  ServerOptions options = test_options();
  options.header_timeout = 20s;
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
