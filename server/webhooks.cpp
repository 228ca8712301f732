// Webhooks: SHA-256 / HMAC (written here, checked against RFC 4231), the Beast http client and
// the delivery worker with its retry schedule.
#include <utility>  // before Asio headers (Boost 1.74 with g++ 12)

#include "server/webhooks.h"

#include <boost/asio.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <spdlog/spdlog.h>

#include <chrono>
#include <cmath>
#include <cstring>

#include "engine/core/error.h"
#include "engine/core/json_io.h"

namespace okrobot::server {

namespace {

// ---- SHA-256 (FIPS 180-4, section 6.2)

constexpr std::uint32_t kRoundConstants[64] = {
    0x428a2f98, 0x71374491, 0xb5c0fbcf, 0xe9b5dba5, 0x3956c25b, 0x59f111f1, 0x923f82a4, 0xab1c5ed5,
    0xd807aa98, 0x12835b01, 0x243185be, 0x550c7dc3, 0x72be5d74, 0x80deb1fe, 0x9bdc06a7, 0xc19bf174,
    0xe49b69c1, 0xefbe4786, 0x0fc19dc6, 0x240ca1cc, 0x2de92c6f, 0x4a7484aa, 0x5cb0a9dc, 0x76f988da,
    0x983e5152, 0xa831c66d, 0xb00327c8, 0xbf597fc7, 0xc6e00bf3, 0xd5a79147, 0x06ca6351, 0x14292967,
    0x27b70a85, 0x2e1b2138, 0x4d2c6dfc, 0x53380d13, 0x650a7354, 0x766a0abb, 0x81c2c92e, 0x92722c85,
    0xa2bfe8a1, 0xa81a664b, 0xc24b8b70, 0xc76c51a3, 0xd192e819, 0xd6990624, 0xf40e3585, 0x106aa070,
    0x19a4c116, 0x1e376c08, 0x2748774c, 0x34b0bcb5, 0x391c0cb3, 0x4ed8aa4a, 0x5b9cca4f, 0x682e6ff3,
    0x748f82ee, 0x78a5636f, 0x84c87814, 0x8cc70208, 0x90befffa, 0xa4506ceb, 0xbef9a3f7, 0xc67178f2,
};

constexpr std::uint32_t rotr(std::uint32_t x, int n) { return (x >> n) | (x << (32 - n)); }

void compress(std::uint32_t state[8], const std::uint8_t block[64]) {
  std::uint32_t w[64];
  for (int t = 0; t < 16; ++t)
    w[t] = (std::uint32_t(block[4 * t]) << 24) | (std::uint32_t(block[4 * t + 1]) << 16) |
           (std::uint32_t(block[4 * t + 2]) << 8) | std::uint32_t(block[4 * t + 3]);
  for (int t = 16; t < 64; ++t) {
    const std::uint32_t s0 = rotr(w[t - 15], 7) ^ rotr(w[t - 15], 18) ^ (w[t - 15] >> 3);
    const std::uint32_t s1 = rotr(w[t - 2], 17) ^ rotr(w[t - 2], 19) ^ (w[t - 2] >> 10);
    w[t] = w[t - 16] + s0 + w[t - 7] + s1;
  }
  std::uint32_t a = state[0], b = state[1], c = state[2], d = state[3];
  std::uint32_t e = state[4], f = state[5], g = state[6], h = state[7];
  for (int t = 0; t < 64; ++t) {
    const std::uint32_t big_s1 = rotr(e, 6) ^ rotr(e, 11) ^ rotr(e, 25);
    const std::uint32_t choose = (e & f) ^ (~e & g);
    const std::uint32_t t1 = h + big_s1 + choose + kRoundConstants[t] + w[t];
    const std::uint32_t big_s0 = rotr(a, 2) ^ rotr(a, 13) ^ rotr(a, 22);
    const std::uint32_t majority = (a & b) ^ (a & c) ^ (b & c);
    const std::uint32_t t2 = big_s0 + majority;
    h = g;
    g = f;
    f = e;
    e = d + t1;
    d = c;
    c = b;
    b = a;
    a = t1 + t2;
  }
  state[0] += a;
  state[1] += b;
  state[2] += c;
  state[3] += d;
  state[4] += e;
  state[5] += f;
  state[6] += g;
  state[7] += h;
}

/// Incremental SHA-256 (HMAC hashes a key block and a message without joining them).
class Sha256 {
 public:
  void update(std::string_view data) {
    for (const char ch : data) {
      buffer_[used_++] = static_cast<std::uint8_t>(ch);
      if (used_ == 64) {
        compress(state_, buffer_);
        used_ = 0;
      }
    }
    length_ += data.size();
  }
  std::array<std::uint8_t, 32> finish() {
    const std::uint64_t bits = length_ * 8;
    const char one = static_cast<char>(0x80);
    update(std::string_view(&one, 1));
    const char zero = 0;
    while (used_ != 56) update(std::string_view(&zero, 1));
    char length_bytes[8];
    for (int k = 0; k < 8; ++k) length_bytes[k] = static_cast<char>((bits >> (56 - 8 * k)) & 0xff);
    update(std::string_view(length_bytes, 8));
    std::array<std::uint8_t, 32> out{};
    for (int k = 0; k < 8; ++k)
      for (int b = 0; b < 4; ++b) out[4 * k + b] = static_cast<std::uint8_t>((state_[k] >> (24 - 8 * b)) & 0xff);
    return out;
  }

 private:
  std::uint32_t state_[8] = {0x6a09e667, 0xbb67ae85, 0x3c6ef372, 0xa54ff53a,
                             0x510e527f, 0x9b05688c, 0x1f83d9ab, 0x5be0cd19};
  std::uint8_t buffer_[64] = {};
  std::size_t used_ = 0;
  std::uint64_t length_ = 0;
};

double unixNow() { return store::nowSeconds(); }

}  // namespace

std::array<std::uint8_t, 32> sha256(std::string_view data) {
  Sha256 h;
  h.update(data);
  return h.finish();
}

std::array<std::uint8_t, 32> hmacSha256(std::string_view key, std::string_view message) {
  std::array<std::uint8_t, 64> block{};
  if (key.size() > 64) {
    const auto digest = sha256(key);
    std::memcpy(block.data(), digest.data(), digest.size());
  } else {
    std::memcpy(block.data(), key.data(), key.size());
  }
  std::string inner_pad(64, '\0'), outer_pad(64, '\0');
  for (int k = 0; k < 64; ++k) {
    inner_pad[k] = static_cast<char>(block[k] ^ 0x36);
    outer_pad[k] = static_cast<char>(block[k] ^ 0x5c);
  }
  Sha256 inner;
  inner.update(inner_pad);
  inner.update(message);
  const auto inner_digest = inner.finish();
  Sha256 outer;
  outer.update(outer_pad);
  outer.update(std::string_view(reinterpret_cast<const char*>(inner_digest.data()), inner_digest.size()));
  return outer.finish();
}

std::string toHex(const std::uint8_t* bytes, std::size_t size) {
  static constexpr char kDigits[] = "0123456789abcdef";
  std::string out;
  out.reserve(size * 2);
  for (std::size_t i = 0; i < size; ++i) {
    out.push_back(kDigits[bytes[i] >> 4]);
    out.push_back(kDigits[bytes[i] & 15]);
  }
  return out;
}

std::string signatureHeader(std::string_view secret, std::int64_t timestamp, std::string_view body) {
  const std::string t = std::to_string(timestamp);
  std::string signed_text;
  signed_text.reserve(t.size() + 1 + body.size());
  signed_text.append(t).append(".").append(body);
  const auto mac = hmacSha256(secret, signed_text);
  return "t=" + t + ",v1=" + toHex(mac.data(), mac.size());
}

HttpUrl parseHttpUrl(const std::string& url, const std::string& field) {
  if (url.rfind("https://", 0) == 0)
    throw Error(Code::invalid_config, "https webhooks are not implemented (no TLS client yet): use http://", field);
  if (url.rfind("http://", 0) != 0)
    throw Error(Code::invalid_config, "expected http://host[:port]/path, got '" + url + "'", field);
  const std::string rest = url.substr(7);
  const auto slash = rest.find('/');
  const std::string authority = rest.substr(0, slash);
  HttpUrl out;
  out.target = slash == std::string::npos ? "/" : rest.substr(slash);
  if (authority.empty() || authority.find('@') != std::string::npos)
    throw Error(Code::invalid_config, "expected http://host[:port]/path (no user info), got '" + url + "'", field);
  std::string port;
  if (authority.front() == '[') {
    const auto close = authority.find(']');
    if (close == std::string::npos) throw Error(Code::invalid_config, "unclosed IPv6 address in '" + url + "'", field);
    out.host = authority.substr(1, close - 1);
    if (close + 1 < authority.size()) {
      if (authority[close + 1] != ':') throw Error(Code::invalid_config, "bad port in '" + url + "'", field);
      port = authority.substr(close + 2);
    }
  } else {
    const auto colon = authority.rfind(':');
    out.host = authority.substr(0, colon);
    if (colon != std::string::npos) port = authority.substr(colon + 1);
  }
  if (out.host.empty()) throw Error(Code::invalid_config, "no host in '" + url + "'", field);
  if (!port.empty() || authority.back() == ':') {
    if (port.empty() || port.size() > 5 || port.find_first_not_of("0123456789") != std::string::npos ||
        std::stoi(port) < 1 || std::stoi(port) > 65535)
      throw Error(Code::invalid_config, "port '" + port + "' of '" + url + "' is not a number in 1..65535", field);
    out.port = port;
  }
  if (out.target.find_first_of(" \r\n") != std::string::npos)
    throw Error(Code::invalid_config, "the path of '" + url + "' has spaces or line breaks", field);
  return out;
}

PostResult httpPost(const std::string& url, const std::vector<std::pair<std::string, std::string>>& headers,
                    const std::string& body, double timeout_s) {
  namespace net = boost::asio;
  namespace beast = boost::beast;
  namespace http = beast::http;
  using tcp = net::ip::tcp;
  HttpUrl target;
  try {
    target = parseHttpUrl(url, "url");
  } catch (const Error& e) {
    return {0, e.what()};
  }
  const auto timeout = std::chrono::milliseconds(static_cast<long long>(timeout_s * 1000));
  net::io_context ioc;
  tcp::resolver resolver(ioc);
  beast::tcp_stream stream(ioc);
  http::request<http::string_body> request{http::verb::post, target.target, 11};
  request.set(http::field::host, target.host + (target.port == "80" ? "" : ":" + target.port));
  request.set(http::field::user_agent, "okrobot-webhooks/1");
  request.set(http::field::content_type, "application/json");
  for (const auto& [name, value] : headers) request.set(name, value);
  request.body() = body;
  request.prepare_payload();
  beast::flat_buffer buffer;
  http::response<http::string_body> response;
  PostResult result;
  bool finished = false;
  const auto fail = [&](const char* what, const beast::error_code& ec) {
    result.error = std::string(what) + ": " + ec.message();
    finished = true;
  };
  // One chain of async steps on this thread's io_context: the stream's expiry bounds each step and
  // run_for() the whole, so a silent receiver costs at most the timeout.
  resolver.async_resolve(target.host, target.port, [&](const beast::error_code& ec, tcp::resolver::results_type results) {
    if (ec) return fail("resolve", ec);
    stream.expires_after(timeout);
    stream.async_connect(results, [&](const beast::error_code& ec, const tcp::endpoint&) {
      if (ec) return fail("connect", ec);
      http::async_write(stream, request, [&](const beast::error_code& ec, std::size_t) {
        if (ec) return fail("send", ec);
        http::async_read(stream, buffer, response, [&](const beast::error_code& ec, std::size_t) {
          if (ec) return fail("answer", ec);
          result.status = static_cast<int>(response.result_int());
          if (result.status < 200 || result.status >= 300)
            result.error = "HTTP " + std::to_string(result.status);
          finished = true;
          beast::error_code ignored;
          stream.socket().shutdown(tcp::socket::shutdown_both, ignored);
        });
      });
    });
  });
  ioc.run_for(timeout);
  if (!finished) {
    result.status = 0;
    result.error = "no answer within " + std::to_string(timeout_s) + " s";
  }
  return result;
}

nlohmann::json deliveryJson(const store::DeliveryRow& row) {
  return {{"id", row.id},
          {"url", row.url},
          {"event", row.event_type},
          {"attempts", row.attempts},
          {"status_code", row.status_code == 0 ? nlohmann::json(nullptr) : nlohmann::json(row.status_code)},
          {"last_error", row.last_error},
          {"delivered", row.delivered},
          {"done", row.done},
          {"next_attempt_at", row.done ? nlohmann::json(nullptr) : nlohmann::json(row.next_at)},
          {"created", row.created},
          {"updated", row.updated}};
}

WebhookDispatcher::WebhookDispatcher(store::Store& store, WebhookOptions options, WebhookSender sender)
    : store_(store), options_(std::move(options)), sender_(std::move(sender)) {
  for (std::size_t i = 0; i < options_.hooks.size(); ++i) {
    parseHttpUrl(options_.hooks[i].url, "webhooks[" + std::to_string(i) + "].url");
    secrets_[options_.hooks[i].url] = options_.hooks[i].secret;
  }
  for (auto row : store_.pendingDeliveries()) {
    if (!secrets_.count(row.url)) {
      // The hook was removed from the config: nothing to sign with, stop trying.
      row.done = true;
      row.last_error = "the webhook is no longer configured";
      row.updated = unixNow();
      store_.updateDelivery(row);
      continue;
    }
    queue_.emplace(row.next_at, row);
  }
  worker_ = std::thread([this] { run(); });
}

WebhookDispatcher::~WebhookDispatcher() { shutdown(); }

void WebhookDispatcher::shutdown() {
  {
    std::lock_guard lock(mutex_);
    stopping_ = true;
  }
  wake_.notify_all();
  if (worker_.joinable()) worker_.join();
}

std::size_t WebhookDispatcher::pending() const {
  std::lock_guard lock(mutex_);
  return queue_.size();
}

void WebhookDispatcher::jobChanged(const std::string& job_id, const std::string& state, const nlohmann::json& job) {
  if (options_.hooks.empty()) return;
  const double now = unixNow();
  const std::string type = "job." + state;
  const std::string body = dumpJson({{"type", type}, {"job", job}, {"time", now}});
  for (const auto& hook : options_.hooks) {
    if (std::find(hook.events.begin(), hook.events.end(), "*") == hook.events.end() &&
        std::find(hook.events.begin(), hook.events.end(), state) == hook.events.end())
      continue;
    store::DeliveryRow row;
    row.id = store::newId("dlv");
    row.job_id = job_id;
    row.url = hook.url;
    row.event_type = type;
    row.body = body;
    row.next_at = now;
    row.created = row.updated = now;
    bool full = false;
    bool stopping = false;
    {
      std::lock_guard lock(mutex_);
      full = queue_.size() >= options_.queue_limit;
      stopping = stopping_;  // stored undone: the next start sends it
    }
    if (full) {
      row.done = true;
      row.last_error = "dropped: too many undelivered webhook events";
    }
    try {
      store_.insertDelivery(row);
    } catch (const Error& e) {
      spdlog::error("webhook {}: cannot record the delivery of {} for {}: {}", hook.url, type, job_id, e.what());
      continue;
    }
    if (full) {
      spdlog::warn("webhook {}: {} of {} dropped (queue full)", hook.url, type, job_id);
      continue;
    }
    if (stopping) continue;
    {
      std::lock_guard lock(mutex_);
      queue_.emplace(row.next_at, std::move(row));
    }
    wake_.notify_all();
  }
}

void WebhookDispatcher::run() {
  std::unique_lock lock(mutex_);
  while (!stopping_) {
    if (queue_.empty()) {
      wake_.wait(lock, [&] { return stopping_ || !queue_.empty(); });
      continue;
    }
    const double wait_s = queue_.begin()->first - unixNow();
    if (wait_s > 0) {
      wake_.wait_for(lock, std::chrono::microseconds(static_cast<long long>(std::min(wait_s, 3600.0) * 1e6)));
      continue;
    }
    store::DeliveryRow row = std::move(queue_.begin()->second);
    queue_.erase(queue_.begin());
    lock.unlock();
    attempt(row);
    lock.lock();
    if (!row.done) queue_.emplace(row.next_at, std::move(row));
  }
}

void WebhookDispatcher::attempt(store::DeliveryRow& row) {
  const auto secret = secrets_.find(row.url);
  const std::int64_t t = static_cast<std::int64_t>(std::floor(unixNow()));
  PostResult result;
  if (secret == secrets_.end()) {
    result.error = "the webhook is no longer configured";
  } else {
    const std::vector<std::pair<std::string, std::string>> headers = {
        {"Okrobot-Signature", signatureHeader(secret->second, t, row.body)},
        {"Okrobot-Event", row.event_type},
        {"Okrobot-Delivery", row.id},
    };
    try {
      result = sender_(row.url, headers, row.body, options_.timeout_s);
    } catch (const std::exception& e) {
      result = {0, std::string("sender failed: ") + e.what()};
    }
  }
  row.attempts += 1;
  row.status_code = result.status;
  row.updated = unixNow();
  if (result.status >= 200 && result.status < 300) {
    row.delivered = row.done = true;
    row.last_error.clear();
  } else {
    row.last_error = result.error.empty() ? "HTTP " + std::to_string(result.status) : result.error;
    if (row.attempts >= options_.max_attempts || secret == secrets_.end()) {
      row.done = true;
      spdlog::warn("webhook {}: {} of job {} not delivered after {} tries: {}", row.url, row.event_type, row.job_id,
                   row.attempts, row.last_error);
    } else {
      row.next_at = row.updated + options_.backoff_s * std::pow(2.0, row.attempts - 1);
    }
  }
  try {
    store_.updateDelivery(row);
  } catch (const Error& e) {
    spdlog::error("webhook {}: cannot record a try of {}: {}", row.url, row.id, e.what());
  }
}

}  // namespace okrobot::server
