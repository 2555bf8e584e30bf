// The routing table without sockets: statuses, error bodies, auth decisions.
#include "protocol/router.hpp"

#include <gtest/gtest.h>

#include "protocol/sha256.hpp"
#include "protocol/tokens.hpp"
#include "tests/protocol/fake_scan_service.hpp"

namespace lamina::protocol {
namespace {

using nlohmann::json;

class RouterTest : public ::testing::Test {
 protected:
  RouterTest()
      : tokens_(TokenStore::parse("viewer " + sha256_hex("v-token") + "\noperator " + sha256_hex("o-token") + "\n")),
        hub_(std::make_shared<EventHub>()),
        service_(hub_, testing::FakeScanOptions{.run_scans = false, .plan_reader = refuse_inverted_range}) {}

  /// The fields of a posted plan are the service's to check (laminad reads
  /// them with its config's [scan] reader); this one refuses z_max <= z_min,
  /// as that reader does, naming the field.
  static Result<ScanPlan> refuse_inverted_range(const ScanPlan& configured, const PlanRequest& plan) {
    auto read = testing::take_plan_fields(configured, plan);
    if (read && !(read.value().z_min < read.value().z_max))
      return ServiceError{ServiceErrorKind::invalid_argument, "scan.z_max: must exceed z_min", "z_max"};
    return read;
  }

  Response call(const std::string& method, const std::string& target, const std::string& token = "o-token",
                const std::string& body = {}, const std::string& if_none_match = {}) {
    Request request{method, target, token.empty() ? "" : "Bearer " + token, if_none_match, body};
    return route(request, service_, tokens_);
  }
  static json body_of(const Response& response) { return json::parse(*response.body); }
  static std::string header(const Response& response, const std::string& name) {
    for (const auto& [key, value] : response.headers)
      if (key == name) return value;
    return {};
  }

  TokenStore tokens_;
  std::shared_ptr<EventHub> hub_;
  testing::FakeScanService service_;
};

TEST_F(RouterTest, StatusShowsEveryField) {
  service_.set_state(ScanState::paused);
  const Response response = call("GET", "/api/v1/status", "v-token");
  ASSERT_EQ(response.status, 200);
  const json status = body_of(response);
  EXPECT_EQ(status["state"], "paused");
  for (const char* field : {"scan_id", "levels_done", "levels_planned", "hits", "current_level_z", "device_state",
                            "mesh_revision", "warnings"})
    EXPECT_TRUE(status.contains(field)) << field;
}

TEST_F(RouterTest, AuthenticationAndRoles) {
  EXPECT_EQ(call("GET", "/api/v1/status", "").status, 401);
  EXPECT_FALSE(header(call("GET", "/api/v1/status", ""), "WWW-Authenticate").empty());
  EXPECT_EQ(call("GET", "/api/v1/status", "wrong").status, 401);
  EXPECT_EQ(route(Request{"GET", "/api/v1/status", "Basic djp2", {}, {}}, service_, tokens_).status, 401);
  EXPECT_EQ(route(Request{"GET", "/api/v1/status", "bearer v-token", {}, {}}, service_, tokens_).status, 200);
  EXPECT_EQ(call("POST", "/api/v1/scan/pause", "v-token").status, 403);
  EXPECT_EQ(call("POST", "/api/v1/machine/home", "v-token").status, 403);
  EXPECT_EQ(service_.calls("home"), 0) << "a refused request must not reach the service";
  EXPECT_EQ(call("POST", "/api/v1/machine/home", "o-token").status, 200);
  EXPECT_EQ(service_.calls("home"), 1);
}

TEST_F(RouterTest, ServesTheLiveViewWithoutAToken) {
  const Response page = call("GET", "/");
  EXPECT_EQ(page.status, 200);
  EXPECT_EQ(page.content_type, "text/html; charset=utf-8");
  EXPECT_NE(page.body->find("/view/app.js"), std::string::npos);
  EXPECT_EQ(call("GET", "/view/three/three.module.js").status, 200);
  EXPECT_EQ(call("POST", "/").status, 404);
}

TEST_F(RouterTest, WhoamiNamesTheTokensRole) {
  EXPECT_EQ(body_of(call("GET", "/api/v1/whoami", "o-token"))["role"], "operator");
  EXPECT_EQ(body_of(call("GET", "/api/v1/whoami", "v-token"))["role"], "viewer");
  EXPECT_EQ(call("GET", "/api/v1/whoami", "").status, 401);
}

TEST_F(RouterTest, UnknownRoutesAndMethods) {
  EXPECT_EQ(call("GET", "/api/v1/nothing").status, 404);
  EXPECT_EQ(call("GET", "/view/nothing.js").status, 404);
  EXPECT_EQ(call("GET", "/api/v2/status").status, 404);
  const Response wrong_method = call("DELETE", "/api/v1/status");
  EXPECT_EQ(wrong_method.status, 405);
  EXPECT_EQ(header(wrong_method, "Allow"), "GET");
  EXPECT_EQ(call("GET", "/api/v1/scan/abort").status, 405);
  EXPECT_EQ(header(call("GET", "/api/v1/scan"), "Allow"), "POST");
  EXPECT_EQ(call("POST", "/api/v1/status", "o-token").status, 405);
  EXPECT_EQ(call("POST", "/api/v1/status", "v-token").status, 405) << "a viewer's POST to a GET endpoint is a 405";
  EXPECT_EQ(body_of(call("GET", "/api/v1/nothing"))["error"], "not_found");
}

TEST_F(RouterTest, MeshHasRevisionAndEtagAndAnswers304) {
  EXPECT_EQ(call("GET", "/api/v1/mesh").status, 404) << "no mesh before a scan";
  service_.set_mesh_triangles(10);
  const Response ply = call("GET", "/api/v1/mesh?format=ply");
  ASSERT_EQ(ply.status, 200);
  EXPECT_EQ(ply.body->rfind("ply\nformat binary_little_endian", 0), 0u);
  EXPECT_EQ(header(ply, "X-Lamina-Revision"), "1");
  const std::string etag = header(ply, "ETag");
  EXPECT_EQ(etag, "\"1-ply\"");
  EXPECT_EQ(call("GET", "/api/v1/mesh?format=ply", "v-token", "", etag).status, 304);
  EXPECT_EQ(call("GET", "/api/v1/mesh", "v-token", "", "\"x\", " + etag).status, 304);
  EXPECT_EQ(call("GET", "/api/v1/mesh?format=stl", "v-token", "", etag).status, 200) << "ETag differs per format";
  service_.set_mesh_triangles(20);
  const Response newer = call("GET", "/api/v1/mesh?format=ply", "v-token", "", etag);
  EXPECT_EQ(newer.status, 200);
  EXPECT_EQ(header(newer, "X-Lamina-Revision"), "2");
  const Response bad = call("GET", "/api/v1/mesh?format=3mf");
  EXPECT_EQ(bad.status, 400);
  EXPECT_EQ(body_of(bad)["field"], "format");
  EXPECT_EQ(call("GET", "/api/v1/mesh?format=o%66f").status, 200) << "percent-decoded";
}

TEST_F(RouterTest, ScanBodiesAreValidatedFieldByField) {
  const Response bad_json = call("POST", "/api/v1/scan", "o-token", "{\"z_min\": ");
  EXPECT_EQ(bad_json.status, 400);
  EXPECT_EQ(body_of(bad_json)["field"], "body");
  const Response not_object = call("POST", "/api/v1/scan", "o-token", "[1, 2]");
  EXPECT_EQ(not_object.status, 400);
  EXPECT_EQ(body_of(not_object)["field"], "body");
  EXPECT_EQ(service_.calls("start_scan"), 0) << "a body that is no JSON object never reaches the service";
  // A field the service refuses comes back as 400 naming the field, and no scan starts.
  const Response bad_field = call("POST", "/api/v1/scan", "o-token", R"({"z_min": 5, "z_max": 2})");
  EXPECT_EQ(bad_field.status, 400);
  EXPECT_EQ(body_of(bad_field)["field"], "z_max");
  EXPECT_EQ(service_.status().state, ScanState::idle);

  const Response started = call("POST", "/api/v1/scan", "o-token", R"({"levels": 3})");
  EXPECT_EQ(started.status, 202);
  EXPECT_EQ(body_of(started)["scan_id"], "scan-1");
  EXPECT_EQ(service_.last_plan(), json({{"levels", 3}}));
  const Response again = call("POST", "/api/v1/scan", "o-token", "");
  EXPECT_EQ(again.status, 409) << "a scan is already running";
  EXPECT_EQ(body_of(again)["error"], "conflict");

  EXPECT_EQ(call("POST", "/api/v1/scan/pause", "o-token", R"({"now": true})").status, 400);
  EXPECT_EQ(body_of(call("POST", "/api/v1/scan/pause", "o-token", R"({"now": true})"))["field"], "now");
  EXPECT_EQ(call("POST", "/api/v1/scan/pause", "o-token", "{}").status, 200);
  EXPECT_EQ(call("POST", "/api/v1/scan/pause", "o-token").status, 409);
  EXPECT_EQ(call("POST", "/api/v1/scan/resume", "o-token").status, 200);
  EXPECT_EQ(call("POST", "/api/v1/scan/abort", "o-token").status, 200);
  EXPECT_EQ(service_.status().state, ScanState::aborted);
  EXPECT_EQ(call("POST", "/api/v1/scan", "o-token").status, 202);
  EXPECT_EQ(service_.last_plan(), std::nullopt) << "an empty body means the configured plan";
}

TEST_F(RouterTest, LevelsAndReport) {
  service_.set_levels(json::array({{{"z", 1.0}}, {{"z", 3.0}}}));
  EXPECT_EQ(body_of(call("GET", "/api/v1/levels")).size(), 2u);
  EXPECT_EQ(body_of(call("GET", "/api/v1/levels/1"))["z"], 3.0);
  EXPECT_EQ(call("GET", "/api/v1/levels/2").status, 404);
  EXPECT_EQ(call("GET", "/api/v1/levels/-1").status, 400);
  EXPECT_EQ(call("GET", "/api/v1/levels/1x").status, 400);
  EXPECT_EQ(call("GET", "/api/v1/levels/99999999999999999999").status, 400);
  EXPECT_EQ(call("GET", "/api/v1/report").status, 404);
  service_.set_report(json{{"topology", {{"genus", 0}}}});
  EXPECT_EQ(body_of(call("GET", "/api/v1/report"))["topology"]["genus"], 0);
}

TEST_F(RouterTest, ServiceErrorsMapToHttpStatuses) {
  service_.fail_next(ServiceErrorKind::unavailable, "the probe is not connected");
  const Response response = call("POST", "/api/v1/machine/stop");
  EXPECT_EQ(response.status, 503);
  EXPECT_EQ(body_of(response)["message"], "the probe is not connected");
  service_.fail_next(ServiceErrorKind::unprocessable, "outside the envelope");
  EXPECT_EQ(call("POST", "/api/v1/scan").status, 422);
  service_.fail_next(ServiceErrorKind::internal, "bug");
  EXPECT_EQ(call("GET", "/api/v1/levels").status, 500);
}

TEST(QueryValue, FindsDecodesAndMisses) {
  EXPECT_EQ(query_value("/x?a=1&format=stl", "format"), "stl");
  EXPECT_EQ(query_value("/x?format", "format"), "");
  EXPECT_EQ(query_value("/x?since=4%32", "since"), "42");
  EXPECT_EQ(query_value("/x", "format"), std::nullopt);
  EXPECT_EQ(query_value("/x?%", "format"), std::nullopt);
  EXPECT_EQ(path_of("/api/v1/mesh?format=ply"), "/api/v1/mesh");
}

}  // namespace
}  // namespace lamina::protocol
