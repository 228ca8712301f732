#include "server/http/ws_auth.h"

#include <gtest/gtest.h>

#include <set>
#include <thread>

namespace okrobot::server {
namespace {

TEST(WsAuth, SplitsSubprotocolHeaders) {
  EXPECT_EQ(splitSubprotocols("okrobot.v1, bearer.abc"),
            (std::vector<std::string>{"okrobot.v1", "bearer.abc"}));
  EXPECT_EQ(splitSubprotocols(" a ,,b,\tc "), (std::vector<std::string>{"a", "b", "c"}));
  EXPECT_TRUE(splitSubprotocols("").empty());
  EXPECT_TRUE(splitSubprotocols(" , ").empty());
}

TEST(WsAuth, FindsCredentialEntries) {
  const auto offered = splitSubprotocols("okrobot.v1, ticket.0123, bearer.tok");
  EXPECT_EQ(subprotocolValue(offered, kBearerSubprotocolPrefix), "tok");
  EXPECT_EQ(subprotocolValue(offered, kTicketSubprotocolPrefix), "0123");
  EXPECT_FALSE(subprotocolValue(splitSubprotocols("okrobot.v1, bearer."), kBearerSubprotocolPrefix));
  EXPECT_FALSE(subprotocolValue(splitSubprotocols("okrobot.v1"), kTicketSubprotocolPrefix));
}

TEST(WsAuth, TicketsAreRandomAndSingleUse) {
  EventTickets tickets;
  std::set<std::string> seen;
  for (int i = 0; i < 100; ++i) {
    const auto t = tickets.issue();
    EXPECT_EQ(t.size(), 32u);
    EXPECT_TRUE(seen.insert(t).second);
  }
  const auto t = tickets.issue();
  EXPECT_TRUE(tickets.redeem(t));
  EXPECT_FALSE(tickets.redeem(t));
  EXPECT_FALSE(tickets.redeem(""));
  EXPECT_FALSE(tickets.redeem(std::string(32, '0')));
}

TEST(WsAuth, TicketsExpire) {
  EventTickets tickets(0.05);
  const auto t = tickets.issue();
  std::this_thread::sleep_for(std::chrono::milliseconds(80));
  EXPECT_FALSE(tickets.redeem(t));
}

TEST(WsAuth, OutstandingTicketsAreBounded) {
  EventTickets tickets(30, 3);
  const auto first = tickets.issue();
  std::this_thread::sleep_for(std::chrono::milliseconds(2));
  const auto second = tickets.issue();
  tickets.issue();
  tickets.issue();  // drops `first`, the closest to expiry
  EXPECT_FALSE(tickets.redeem(first));
  EXPECT_TRUE(tickets.redeem(second));
}

}  // namespace
}  // namespace okrobot::server
