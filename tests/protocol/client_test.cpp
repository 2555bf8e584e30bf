#include "protocol/client.hpp"

#include <gtest/gtest.h>

namespace lamina::protocol {
namespace {

TEST(ParseUrl, TakesHostPortAndPrefix) {
  const Endpoint plain = parse_url("http://127.0.0.1:8470");
  EXPECT_EQ(plain.host, "127.0.0.1");
  EXPECT_EQ(plain.port, "8470");
  EXPECT_EQ(plain.base_path, "");
  EXPECT_EQ(parse_url("http://scanner").port, "8470");
  EXPECT_EQ(parse_url("http://scanner/lamina/").base_path, "/lamina");
  const Endpoint v6 = parse_url("http://[::1]:9000");
  EXPECT_EQ(v6.host, "::1");
  EXPECT_EQ(v6.port, "9000");
}

TEST(ParseUrl, RefusesWhatItCannotServe) {
  EXPECT_THROW(parse_url("https://scanner"), std::invalid_argument);
  EXPECT_THROW(parse_url("scanner:8470"), std::invalid_argument);
  EXPECT_THROW(parse_url("http://"), std::invalid_argument);
  EXPECT_THROW(parse_url("http://host:99999"), std::invalid_argument);
  EXPECT_THROW(parse_url("http://host:80a"), std::invalid_argument);
  EXPECT_THROW(parse_url("http://[::1"), std::invalid_argument);
}

TEST(HttpRequest, AnUnreachableServerIsReportedAsSuch) {
  ClientOptions options;
  options.endpoint = parse_url("http://127.0.0.1:1");
  try {
    http_request(options, "GET", "/api/v1/status");
    FAIL() << "no error";
  } catch (const ClientError& error) {
    EXPECT_EQ(error.kind(), ClientError::Kind::unreachable);
  }
}

}  // namespace
}  // namespace lamina::protocol
