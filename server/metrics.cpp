#include "server/metrics.h"

#include <sstream>

namespace okrobot::server {

void Metrics::observeRequest(const std::string& route, const std::string& method, int status, double seconds) {
  std::lock_guard lock(mutex_);
  ++requests_[{route, method, status}];
  auto& counts = buckets_[route];
  for (std::size_t i = 0; i < kBuckets.size(); ++i)
    if (seconds <= kBuckets[i]) ++counts[i];
  ++counts[kBuckets.size()];
  auto& sum = sums_[route];
  sum.first += seconds;
  ++sum.second;
}

void Metrics::addGauge(std::string name, std::string help,
                       std::function<std::vector<std::pair<std::string, double>>()> read) {
  std::lock_guard lock(mutex_);
  gauges_.push_back({std::move(name), std::move(help), std::move(read)});
}

std::string Metrics::render() const {
  std::ostringstream out;
  std::lock_guard lock(mutex_);
  out << "# HELP okrobot_http_requests_total HTTP requests answered, by route pattern, method and status.\n"
         "# TYPE okrobot_http_requests_total counter\n";
  for (const auto& [key, count] : requests_) {
    const auto& [route, method, status] = key;
    out << "okrobot_http_requests_total{route=\"" << route << "\",method=\"" << method << "\",status=\"" << status
        << "\"} " << count << "\n";
  }
  out << "# HELP okrobot_http_request_duration_seconds Time from request header to response written.\n"
         "# TYPE okrobot_http_request_duration_seconds histogram\n";
  for (const auto& [route, counts] : buckets_) {
    for (std::size_t i = 0; i < kBuckets.size(); ++i)
      out << "okrobot_http_request_duration_seconds_bucket{route=\"" << route << "\",le=\"" << kBuckets[i] << "\"} "
          << counts[i] << "\n";
    out << "okrobot_http_request_duration_seconds_bucket{route=\"" << route << "\",le=\"+Inf\"} "
        << counts[kBuckets.size()] << "\n";
    const auto& sum = sums_.at(route);
    out << "okrobot_http_request_duration_seconds_sum{route=\"" << route << "\"} " << sum.first << "\n";
    out << "okrobot_http_request_duration_seconds_count{route=\"" << route << "\"} " << sum.second << "\n";
  }
  out << "# HELP okrobot_open_connections Open HTTP connections (WebSocket included).\n"
         "# TYPE okrobot_open_connections gauge\nokrobot_open_connections "
      << open_connections.load() << "\n";
  out << "# HELP okrobot_websocket_clients Connected WebSocket clients.\n"
         "# TYPE okrobot_websocket_clients gauge\nokrobot_websocket_clients "
      << websocket_clients.load() << "\n";
  for (const auto& gauge : gauges_) {
    out << "# HELP " << gauge.name << " " << gauge.help << "\n# TYPE " << gauge.name << " gauge\n";
    for (const auto& [labels, value] : gauge.read())
      out << gauge.name << (labels.empty() ? "" : "{" + labels + "}") << " " << value << "\n";
  }
  return out.str();
}

}  // namespace okrobot::server
