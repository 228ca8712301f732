#pragma once
/// How browsers authenticate the WebSocket upgrade of GET /api/v1/events (api/events.md): they
/// cannot set an Authorization header there, and a token in the URL ends up in logs and history.
/// Two ways instead:
///  - subprotocols: `Sec-WebSocket-Protocol: okrobot.v1, bearer.<token>`; the server answers with
///    `okrobot.v1` and never echoes the token;
///  - a ticket: POST /api/v1/events/ticket (authenticated as usual) returns a random ticket that
///    opens one WebSocket within kTicketTtlS seconds, offered as `ticket.<ticket>` next to
///    `okrobot.v1`.

#include <chrono>
#include <cstddef>
#include <mutex>
#include <optional>
#include <string>
#include <string_view>
#include <unordered_map>
#include <vector>

namespace okrobot::server {

/// The subprotocol the events endpoint speaks (and answers with when a client offers it).
inline constexpr std::string_view kEventsSubprotocol = "okrobot.v1";
/// Subprotocol prefixes that carry credentials.
inline constexpr std::string_view kBearerSubprotocolPrefix = "bearer.";
inline constexpr std::string_view kTicketSubprotocolPrefix = "ticket.";
/// Seconds a ticket stays redeemable.
inline constexpr double kTicketTtlS = 30.0;

/// The entries of a Sec-WebSocket-Protocol header value ("a, b,c" -> {"a","b","c"}), trimmed,
/// empty entries dropped.
std::vector<std::string> splitSubprotocols(std::string_view header_value);

/// The part after `prefix` of the first entry of `subprotocols` that starts with it, if any.
std::optional<std::string> subprotocolValue(const std::vector<std::string>& subprotocols,
                                            std::string_view prefix);

/// Single-use, short-lived WebSocket tickets. Thread-safe; bounded (the oldest outstanding ticket
/// is dropped when `max_outstanding` are waiting, expired ones are dropped on every call).
class EventTickets {
 public:
  using Clock = std::chrono::steady_clock;

  explicit EventTickets(double ttl_s = kTicketTtlS, std::size_t max_outstanding = 4096);

  /// A new ticket (32 hex digits from std::random_device), redeemable once within the TTL.
  std::string issue();
  /// True (and the ticket is gone) when `ticket` was issued, not yet redeemed and not expired.
  bool redeem(const std::string& ticket);
  /// Seconds a ticket lives.
  double ttlSeconds() const { return ttl_s_; }

 private:
  void dropExpired(Clock::time_point now);

  const double ttl_s_;
  const std::size_t max_outstanding_;
  std::mutex mutex_;
  std::unordered_map<std::string, Clock::time_point> expiry_;  ///< ticket -> when it expires
};

}  // namespace okrobot::server
