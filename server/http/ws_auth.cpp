#include "server/http/ws_auth.h"

#include <algorithm>
#include <random>

namespace okrobot::server {

std::vector<std::string> splitSubprotocols(std::string_view header_value) {
  std::vector<std::string> out;
  std::size_t start = 0;
  while (start <= header_value.size()) {
    const std::size_t comma = std::min(header_value.find(',', start), header_value.size());
    std::string_view item = header_value.substr(start, comma - start);
    while (!item.empty() && (item.front() == ' ' || item.front() == '\t')) item.remove_prefix(1);
    while (!item.empty() && (item.back() == ' ' || item.back() == '\t')) item.remove_suffix(1);
    if (!item.empty()) out.emplace_back(item);
    start = comma + 1;
  }
  return out;
}

std::optional<std::string> subprotocolValue(const std::vector<std::string>& subprotocols,
                                            std::string_view prefix) {
  for (const auto& entry : subprotocols)
    if (entry.size() > prefix.size() && std::string_view(entry).substr(0, prefix.size()) == prefix)
      return entry.substr(prefix.size());
  return std::nullopt;
}

EventTickets::EventTickets(double ttl_s, std::size_t max_outstanding)
    : ttl_s_(ttl_s), max_outstanding_(std::max<std::size_t>(1, max_outstanding)) {}

std::string EventTickets::issue() {
  // std::random_device reads the kernel's CSPRNG on Linux; a ticket is 128 random bits.
  std::random_device random;
  static constexpr char kHex[] = "0123456789abcdef";
  std::string ticket;
  for (int word = 0; word < 4; ++word) {
    std::uint32_t bits = random();
    for (int nibble = 0; nibble < 8; ++nibble, bits >>= 4) ticket.push_back(kHex[bits & 0xf]);
  }
  const auto now = Clock::now();
  const auto expires =
      now + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(ttl_s_));
  std::lock_guard lock(mutex_);
  dropExpired(now);
  if (expiry_.size() >= max_outstanding_) {
    // Bounded: the ticket closest to expiry goes first.
    auto oldest = std::min_element(expiry_.begin(), expiry_.end(),
                                   [](const auto& a, const auto& b) { return a.second < b.second; });
    expiry_.erase(oldest);
  }
  expiry_[ticket] = expires;
  return ticket;
}

bool EventTickets::redeem(const std::string& ticket) {
  const auto now = Clock::now();
  std::lock_guard lock(mutex_);
  dropExpired(now);
  return expiry_.erase(ticket) == 1;
}

void EventTickets::dropExpired(Clock::time_point now) {
  std::erase_if(expiry_, [now](const auto& entry) { return entry.second <= now; });
}

}  // namespace okrobot::server
