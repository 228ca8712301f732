#include "engine/core/states.h"

#include <gtest/gtest.h>

#include <set>
#include <string>

namespace okrobot {
namespace {

template <class State, std::size_t N, class Parse>
void roundTrips(const std::array<State, N>& all, Parse parse) {
  std::set<std::string_view> names;
  for (State s : all) {
    const std::string_view name = toString(s);
    EXPECT_NE(name, "unknown");
    EXPECT_TRUE(names.insert(name).second) << "duplicate " << name;
    ASSERT_TRUE(parse(name).has_value()) << name;
    EXPECT_EQ(*parse(name), s) << name;
  }
  EXPECT_FALSE(parse("").has_value());
  EXPECT_FALSE(parse("READY").has_value());
  EXPECT_FALSE(parse("bogus").has_value());
}

TEST(States, NamesRoundTrip) {
  roundTrips(allScanStates(), parseScanState);
  roundTrips(allMapStates(), parseMapState);
  roundTrips(allJobStates(), parseJobState);
}

TEST(States, NamesAreTheStoredAndApiStrings) {
  // These strings are SQLite column values and JSON fields: they must never change.
  EXPECT_EQ(toString(ScanState::indexing), "indexing");
  EXPECT_EQ(toString(ScanState::ready), "ready");
  EXPECT_EQ(toString(ScanState::invalid), "invalid");
  EXPECT_EQ(toString(MapState::building), "building");
  EXPECT_EQ(toString(MapState::canceled), "canceled");
  std::string joined;
  for (JobState s : allJobStates()) joined += std::string(toString(s)) + "|";
  EXPECT_EQ(joined, "queued|executing|canceling|succeeded|failed|canceled|");
}

TEST(States, TerminalStates) {
  EXPECT_FALSE(isTerminal(ScanState::indexing));
  EXPECT_TRUE(isTerminal(ScanState::invalid));
  EXPECT_FALSE(isTerminal(MapState::building));
  EXPECT_TRUE(isTerminal(MapState::failed));
  EXPECT_FALSE(isTerminal(JobState::queued));
  EXPECT_FALSE(isTerminal(JobState::executing));
  EXPECT_FALSE(isTerminal(JobState::canceling));
  EXPECT_TRUE(isTerminal(JobState::succeeded));
  EXPECT_TRUE(isTerminal(JobState::failed));
  EXPECT_TRUE(isTerminal(JobState::canceled));
  EXPECT_EQ(toString(static_cast<JobState>(42)), "unknown");
}

}  // namespace
}  // namespace okrobot
