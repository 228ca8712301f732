#pragma once
/// Prometheus metrics: request counters by route/method/status, a latency histogram, and gauges
/// read at scrape time. Thread-safe.

#include <array>
#include <atomic>
#include <functional>
#include <map>
#include <mutex>
#include <string>
#include <tuple>
#include <vector>

namespace okrobot::server {

class Metrics {
 public:
  /// Record one answered request. `route` is the matched pattern (bounded cardinality).
  void observeRequest(const std::string& route, const std::string& method, int status, double seconds);
  /// A gauge whose value is read when /metrics is scraped; `labels` like `state="queued"` or "".
  void addGauge(std::string name, std::string help,
                std::function<std::vector<std::pair<std::string, double>>()> read);
  /// Prometheus text exposition format 0.0.4.
  std::string render() const;

  std::atomic<long> open_connections{0};
  std::atomic<long> websocket_clients{0};

 private:
  static constexpr std::array<double, 12> kBuckets = {0.0005, 0.001, 0.0025, 0.005, 0.01, 0.025,
                                                      0.05,   0.1,   0.25,   0.5,   1,    5};
  struct Gauge {
    std::string name, help;
    std::function<std::vector<std::pair<std::string, double>>()> read;
  };
  mutable std::mutex mutex_;
  std::map<std::tuple<std::string, std::string, int>, long> requests_;
  std::map<std::string, std::array<long, kBuckets.size() + 1>> buckets_;  // per route; last = +Inf
  std::map<std::string, std::pair<double, long>> sums_;                  // per route: sum, count
  std::vector<Gauge> gauges_;
};

}  // namespace okrobot::server
