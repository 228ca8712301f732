#include <gtest/gtest.h>

#include "server/http/problem.h"
#include "server/http/router.h"

namespace okrobot::server {
namespace {

TEST(Problem, EveryCodeMapsToAnErrorStatus) {
  for (int c = 0; c <= static_cast<int>(Code::internal); ++c) {
    const auto code = static_cast<Code>(c);
    const int status = httpStatusFor(code);
    EXPECT_GE(status, 400) << codeName(code);
    EXPECT_LT(status, 600) << codeName(code);
    EXPECT_NE(codeName(code), "") << c;
  }
  EXPECT_EQ(httpStatusFor(Code::not_found), 404);
  EXPECT_EQ(httpStatusFor(Code::unauthorized), 401);
  EXPECT_EQ(httpStatusFor(Code::payload_too_large), 413);
  EXPECT_EQ(httpStatusFor(Code::not_implemented), 501);
  EXPECT_EQ(httpStatusFor(Code::conflict), 409);
}

TEST(Problem, BodyIsRfc9457WithField) {
  const auto r = problemResponse(Error(Code::invalid_argument, "pick must not be empty", "pick"), "/api/v1/jobs", "req_1");
  EXPECT_EQ(r.status, 400);
  EXPECT_EQ(r.content_type, "application/problem+json");
  const auto body = nlohmann::json::parse(r.body);
  EXPECT_EQ(body["type"], "https://okrobot.dev/problems/invalid_argument");
  EXPECT_EQ(body["title"], "Bad Request");
  EXPECT_EQ(body["status"], 400);
  EXPECT_EQ(body["detail"], "pick must not be empty");
  EXPECT_EQ(body["field"], "pick");
  EXPECT_EQ(body["instance"], "/api/v1/jobs");
  EXPECT_EQ(body["request_id"], "req_1");
}

TEST(Router, MatchesParamsSuffixesAndReports405) {
  Router router;
  auto h = [](Request&, Reply) {};
  router.add({.method = "GET", .pattern = "/api/v1/scans/{id}", .handler = h});
  router.add({.method = "DELETE", .pattern = "/api/v1/scans/{id}", .handler = h});
  router.add({.method = "GET", .pattern = "/api/v1/scans/{id}/frames/{n}.jpg", .handler = h});
  auto m = router.match("GET", "/api/v1/scans/scan_1/frames/12.jpg");
  ASSERT_TRUE(m.route);
  EXPECT_EQ(m.params["id"], "scan_1");
  EXPECT_EQ(m.params["n"], "12");
  EXPECT_FALSE(router.match("GET", "/api/v1/scans/scan_1/frames/12.png").route);
  auto head = router.match("HEAD", "/api/v1/scans/x");
  EXPECT_TRUE(head.route) << "HEAD falls back to GET";
  auto post = router.match("POST", "/api/v1/scans/x");
  EXPECT_FALSE(post.route);
  EXPECT_EQ(post.allowed, (std::vector<std::string>{"GET", "DELETE"}));
  EXPECT_TRUE(router.match("GET", "/api/v1/nothing").allowed.empty());
}

TEST(Router, UrlDecode) {
  EXPECT_EQ(urlDecode("blue%20mug"), "blue mug");
  EXPECT_EQ(urlDecode("%zz%4"), "%zz%4");
  EXPECT_EQ(urlDecode("a%2Fb"), "a/b");
}

}  // namespace
}  // namespace okrobot::server
