// Webhook signing (SHA-256 against FIPS 180-4 examples, HMAC-SHA256 against RFC 4231), URL
// checks, and the dispatcher's retries with a fake sender (the real HTTP path is covered by
// tests/integration/test_jobs_api.py against a Python receiver).
#include "server/webhooks.h"

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <filesystem>
#include <mutex>
#include <thread>

#include "engine/core/error.h"

namespace okrobot::server {
namespace {

using namespace std::chrono_literals;

std::string hex(const std::array<std::uint8_t, 32>& d) { return toHex(d.data(), d.size()); }

TEST(Sha256, FipsExamples) {
  EXPECT_EQ(hex(sha256("")), "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
  EXPECT_EQ(hex(sha256("abc")), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  EXPECT_EQ(hex(sha256("abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq")),
            "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1");
  EXPECT_EQ(hex(sha256(std::string(1000000, 'a'))),
            "cdc76e5c9914fb9281a1c7e284d73e67f1809a48a497200e046d39ccc7112cd0");
}

// RFC 4231 section 4: test cases 1, 2, 3, 4, 6, 7 (case 5 is a truncated output).
TEST(HmacSha256, Rfc4231Vectors) {
  struct Case {
    std::string key, data, mac;
  };
  std::string key4;
  for (int i = 1; i <= 25; ++i) key4.push_back(static_cast<char>(i));
  const std::vector<Case> cases = {
      {std::string(20, '\x0b'), "Hi There", "b0344c61d8db38535ca8afceaf0bf12b881dc200c9833da726e9376c2e32cff7"},
      {"Jefe", "what do ya want for nothing?", "5bdcc146bf60754e6a042426089575c75a003f089d2739839dec58b964ec3843"},
      {std::string(20, '\xaa'), std::string(50, '\xdd'),
       "773ea91e36800e46854db8ebd09181a72959098b3ef8c122d9635514ced565fe"},
      {key4, std::string(50, '\xcd'), "82558a389a443c0ea4cc819899f2083a85f0faa3e578f8077a2e3ff46729665b"},
      {std::string(131, '\xaa'), "Test Using Larger Than Block-Size Key - Hash Key First",
       "60e431591ee0b67f0d8a26aacbf5b77f8e0bc6213728c5140546040f0ee37f54"},
      {std::string(131, '\xaa'),
       "This is a test using a larger than block-size key and a larger than block-size data. The key needs to be "
       "hashed before being used by the HMAC algorithm.",
       "9b09ffa71b942fcb27635fbcd5b0e944bfdc63644f0713938a7f51535c3a35e2"},
  };
  for (std::size_t i = 0; i < cases.size(); ++i)
    EXPECT_EQ(hex(hmacSha256(cases[i].key, cases[i].data)), cases[i].mac) << "case " << i;
}

TEST(Webhooks, SignatureHeaderSignsTimestampDotBody) {
  // Python: hmac.new(b"secret-key", b'1700000000.{"a":1}', hashlib.sha256).hexdigest()
  EXPECT_EQ(signatureHeader("secret-key", 1700000000, R"({"a":1})"),
            "t=1700000000,v1=7311449d99aa882d3471459eab2f09da94fb15f2c1c678f4367531554cf36a96");
}

TEST(Webhooks, UrlsAreCheckedNamingTheField) {
  const auto url = parseHttpUrl("http://127.0.0.1:8123/api/webhook/okrobot?x=1", "webhooks[0].url");
  EXPECT_EQ(url.host, "127.0.0.1");
  EXPECT_EQ(url.port, "8123");
  EXPECT_EQ(url.target, "/api/webhook/okrobot?x=1");
  const auto bare = parseHttpUrl("http://example.lan", "f");
  EXPECT_EQ(bare.port, "80");
  EXPECT_EQ(bare.target, "/");
  EXPECT_EQ(parseHttpUrl("http://[::1]:9/x", "f").host, "::1");
  for (const char* bad : {"https://example.lan/", "ftp://x/", "http://", "http://:80/", "http://h:0/", "http://h:99999/",
                          "http://user@h/", "http://h/a b"}) {
    try {
      parseHttpUrl(bad, "webhooks[2].url");
      ADD_FAILURE() << bad << " accepted";
    } catch (const Error& e) {
      EXPECT_EQ(e.code(), Code::invalid_config) << bad;
      EXPECT_EQ(e.field(), "webhooks[2].url") << bad;
    }
  }
}

TEST(Webhooks, PostToAClosedPortFailsQuicklyWithAReason) {
  const auto start = std::chrono::steady_clock::now();
  const PostResult r = httpPost("http://127.0.0.1:1/hook", {}, "{}", 2.0);
  EXPECT_EQ(r.status, 0);
  EXPECT_FALSE(r.error.empty());
  EXPECT_LT(std::chrono::steady_clock::now() - start, 3s);
}

class DispatcherTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::filesystem::temp_directory_path() / store::newId("okrobot-webhook-test");
    std::filesystem::create_directories(dir_);
    store_ = std::make_unique<store::Store>((dir_ / "okrobot.db").string());
  }
  void TearDown() override {
    store_.reset();
    std::filesystem::remove_all(dir_);
  }
  std::vector<store::DeliveryRow> waitDone(const std::string& job_id, std::size_t n) {
    const auto deadline = std::chrono::steady_clock::now() + 5s;
    std::vector<store::DeliveryRow> rows;
    while (std::chrono::steady_clock::now() < deadline) {
      rows = store_->deliveries(job_id);
      std::size_t done = 0;
      for (const auto& r : rows) done += r.done;
      if (rows.size() >= n && done == rows.size()) return rows;
      std::this_thread::sleep_for(5ms);
    }
    ADD_FAILURE() << "deliveries of " << job_id << " not done";
    return rows;
  }
  std::filesystem::path dir_;
  std::unique_ptr<store::Store> store_;
};

TEST_F(DispatcherTest, RetriesWithBackoffUntilA2xxAndSignsEveryTry) {
  std::mutex mutex;
  std::vector<std::pair<std::string, std::string>> seen;  // signature, body
  std::vector<double> times;
  int calls = 0;
  WebhookSender sender = [&](const std::string& url, const std::vector<std::pair<std::string, std::string>>& headers,
                             const std::string& body, double) {
    std::lock_guard lock(mutex);
    EXPECT_EQ(url, "http://127.0.0.1:9/hook");
    std::string signature;
    for (const auto& [k, v] : headers)
      if (k == "Okrobot-Signature") signature = v;
    seen.emplace_back(signature, body);
    times.push_back(store::nowSeconds());
    return ++calls < 3 ? PostResult{500, "HTTP 500"} : PostResult{204, ""};
  };
  WebhookOptions options;
  options.hooks = {{"http://127.0.0.1:9/hook", "0123456789", {"*"}}};
  options.backoff_s = 0.05;
  WebhookDispatcher dispatcher(*store_, options, sender);
  dispatcher.jobChanged("job_1", "succeeded", {{"id", "job_1"}, {"state", "succeeded"}});
  const auto rows = waitDone("job_1", 1);
  ASSERT_EQ(rows.size(), 1u);
  EXPECT_TRUE(rows[0].delivered);
  EXPECT_EQ(rows[0].attempts, 3);
  EXPECT_EQ(rows[0].status_code, 204);
  EXPECT_EQ(rows[0].event_type, "job.succeeded");
  std::lock_guard lock(mutex);
  ASSERT_EQ(seen.size(), 3u);
  EXPECT_GE(times[1] - times[0], 0.045);  // 1x backoff
  EXPECT_GE(times[2] - times[1], 0.095);  // 2x backoff
  for (const auto& [signature, body] : seen) {
    const auto t = std::stoll(signature.substr(2, signature.find(',') - 2));
    EXPECT_EQ(signature, signatureHeader("0123456789", t, body));
    const auto json = nlohmann::json::parse(body);
    EXPECT_EQ(json["type"], "job.succeeded");
    EXPECT_EQ(json["job"]["id"], "job_1");
    EXPECT_TRUE(json["time"].is_number());
  }
}

TEST_F(DispatcherTest, GivesUpAfterMaxAttemptsAndFiltersByState) {
  std::atomic<int> calls{0};
  WebhookSender sender = [&](const std::string&, const auto&, const std::string&, double) {
    ++calls;
    return PostResult{0, "connect: refused"};
  };
  WebhookOptions options;
  options.hooks = {{"http://h/a", "0123456789", {"failed"}}, {"http://h/b", "abcdefghij", {"succeeded"}}};
  options.backoff_s = 0.01;
  options.max_attempts = 3;
  WebhookDispatcher dispatcher(*store_, options, sender);
  dispatcher.jobChanged("job_2", "executing", {{"id", "job_2"}});  // no hook wants it
  dispatcher.jobChanged("job_2", "failed", {{"id", "job_2"}});     // only hook a
  const auto rows = waitDone("job_2", 1);
  ASSERT_EQ(rows.size(), 1u);
  EXPECT_EQ(rows[0].url, "http://h/a");
  EXPECT_FALSE(rows[0].delivered);
  EXPECT_TRUE(rows[0].done);
  EXPECT_EQ(rows[0].attempts, 3);
  EXPECT_EQ(rows[0].last_error, "connect: refused");
  EXPECT_EQ(calls.load(), 3);
}

TEST_F(DispatcherTest, UndoneDeliveriesResumeAfterARestart) {
  store::DeliveryRow row;
  row.id = "dlv_1";
  row.job_id = "job_3";
  row.url = "http://h/a";
  row.event_type = "job.failed";
  row.body = "{}";
  row.attempts = 1;
  row.next_at = store::nowSeconds();
  row.created = row.updated = row.next_at;
  store_->insertDelivery(row);
  std::atomic<int> calls{0};
  WebhookOptions options;
  options.hooks = {{"http://h/a", "0123456789", {"*"}}};
  WebhookDispatcher dispatcher(*store_, options, [&](const std::string&, const auto&, const std::string&, double) {
    ++calls;
    return PostResult{200, ""};
  });
  const auto rows = waitDone("job_3", 1);
  ASSERT_EQ(rows.size(), 1u);
  EXPECT_TRUE(rows[0].delivered);
  EXPECT_EQ(rows[0].attempts, 2);
  EXPECT_EQ(calls.load(), 1);
}

TEST_F(DispatcherTest, HttpsHooksFailAtStartUp) {
  WebhookOptions options;
  options.hooks = {{"https://h/a", "0123456789", {"*"}}};
  try {
    WebhookDispatcher dispatcher(*store_, options);
    ADD_FAILURE() << "https accepted";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), Code::invalid_config);
    EXPECT_EQ(e.field(), "webhooks[0].url");
  }
}

}  // namespace
}  // namespace okrobot::server
