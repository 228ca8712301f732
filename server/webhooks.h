#pragma once
/// Signed webhooks on job changes (config `webhooks: [{url, secret, events}]`).
///
/// Every job state change whose state a hook lists (or "*") becomes one delivery: the body
/// `{"type": "job.<state>", "job": {...}, "time": <unix s>}` is POSTed to the hook's http:// URL
/// with `Okrobot-Signature: t=<unix s>,v1=<hex HMAC-SHA256(secret, "<t>.<body>")>` (Stripe's
/// scheme: the timestamp is signed with the body, so a receiver can refuse replays), plus
/// `Okrobot-Event` and `Okrobot-Delivery` headers. A delivery that gets no 2xx is tried again
/// after backoff_s, 2*backoff_s, 4*backoff_s ... up to max_attempts tries; each try's outcome is
/// stored (store::DeliveryRow) and shown on the job. Deliveries run on the dispatcher's own
/// thread: they never block a job, the job runner or an I/O thread. Undone deliveries resume
/// after a restart.
///
/// HMAC-SHA256 is this file's own SHA-256 (FIPS 180-4) and HMAC (RFC 2104), checked against the
/// RFC 4231 vectors in tests/unit/server/webhooks_test.cpp.

#include <array>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <map>
#include <mutex>
#include <string>
#include <string_view>
#include <thread>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "engine/core/config.h"
#include "engine/store/store.h"

namespace okrobot::server {

/// SHA-256 of `data` (32 bytes).
std::array<std::uint8_t, 32> sha256(std::string_view data);
/// HMAC-SHA256 of `message` keyed by `key` (RFC 2104; keys longer than 64 bytes are hashed first).
std::array<std::uint8_t, 32> hmacSha256(std::string_view key, std::string_view message);
/// Lower-case hex of `bytes`.
std::string toHex(const std::uint8_t* bytes, std::size_t size);

/// The `Okrobot-Signature` header value for `body` sent at `timestamp` (unix seconds):
/// "t=<timestamp>,v1=<hex HMAC-SHA256(secret, "<timestamp>.<body>")>".
std::string signatureHeader(std::string_view secret, std::int64_t timestamp, std::string_view body);

/// An http:// URL split for a client.
struct HttpUrl {
  std::string host;
  std::string port = "80";
  std::string target = "/";  ///< path and query, starting with '/'
};
/// Parses http://host[:port][/path]; throws Error(Code::invalid_config, field) naming what is
/// wrong (https is not implemented: no TLS client).
HttpUrl parseHttpUrl(const std::string& url, const std::string& field);

/// What one POST got: the HTTP status (0 when no answer came) and, when it failed, why.
struct PostResult {
  int status = 0;
  std::string error;
};

/// Sends one POST; blocking, at most `timeout_s`. The default is httpPost.
using WebhookSender = std::function<PostResult(const std::string& url,
                                               const std::vector<std::pair<std::string, std::string>>& headers,
                                               const std::string& body, double timeout_s)>;

/// POST `body` (application/json) to an http:// `url` with Boost.Beast, on a private io_context;
/// connect, send and the answer together take at most `timeout_s`. Never throws.
PostResult httpPost(const std::string& url, const std::vector<std::pair<std::string, std::string>>& headers,
                    const std::string& body, double timeout_s);

/// How deliveries are made.
struct WebhookOptions {
  std::vector<WebhookConfig> hooks;
  int max_attempts = 5;       ///< tries per delivery
  double backoff_s = 1;       ///< wait before the 2nd try; doubles each time
  double timeout_s = 5;       ///< per try
  std::size_t queue_limit = 1000;  ///< undone deliveries kept; beyond, new ones are recorded as dropped
};

/// The dispatcher (see the file comment). Thread-safe.
class WebhookDispatcher {
 public:
  /// Checks every hook's URL (Error(invalid_config) naming webhooks[i].url), starts the worker
  /// thread and resumes the store's undone deliveries.
  WebhookDispatcher(store::Store& store, WebhookOptions options, WebhookSender sender = httpPost);
  /// shutdown().
  ~WebhookDispatcher();
  WebhookDispatcher(const WebhookDispatcher&) = delete;
  WebhookDispatcher& operator=(const WebhookDispatcher&) = delete;

  /// A job reached `state`: queue one delivery per hook that wants it (rows stored before this
  /// returns; the POSTs happen later on the worker). `job` is the job as the API shows it.
  void jobChanged(const std::string& job_id, const std::string& state, const nlohmann::json& job);

  /// Stop the worker (a try in flight ends within its timeout); undone deliveries stay stored
  /// and resume at the next start. Idempotent.
  void shutdown();

  /// Deliveries waiting for their next try.
  std::size_t pending() const;
  bool enabled() const { return !options_.hooks.empty(); }

 private:
  void run();
  void attempt(store::DeliveryRow& row);

  store::Store& store_;
  WebhookOptions options_;
  WebhookSender sender_;
  std::map<std::string, std::string> secrets_;  // url -> secret
  mutable std::mutex mutex_;
  std::condition_variable wake_;
  bool stopping_ = false;
  std::multimap<double, store::DeliveryRow> queue_;  // by next_at (unix s)
  std::thread worker_;
};

/// A delivery as the API shows it on its job.
nlohmann::json deliveryJson(const store::DeliveryRow& row);

}  // namespace okrobot::server
