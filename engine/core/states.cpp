#include "engine/core/states.h"

#include <cstddef>

namespace okrobot {

namespace {

// Names indexed by the enum's value; the arrays' sizes are checked against all*States() below.
constexpr std::array<std::string_view, 3> kScanNames = {"indexing", "ready", "invalid"};
constexpr std::array<std::string_view, 5> kMapNames = {"building", "ready", "failed", "canceled", "invalid"};
constexpr std::array<std::string_view, 6> kJobNames = {"queued",    "executing", "canceling",
                                                       "succeeded", "failed",    "canceled"};

template <class State, std::size_t N>
std::string_view nameOf(const std::array<std::string_view, N>& names, State state) {
  const auto i = static_cast<std::size_t>(state);
  return i < N ? names[i] : std::string_view("unknown");
}

template <class State, std::size_t N>
std::optional<State> parse(const std::array<std::string_view, N>& names, std::string_view name) {
  for (std::size_t i = 0; i < N; ++i)
    if (names[i] == name) return static_cast<State>(i);
  return std::nullopt;
}

}  // namespace

std::string_view toString(ScanState s) { return nameOf(kScanNames, s); }
std::string_view toString(MapState s) { return nameOf(kMapNames, s); }
std::string_view toString(JobState s) { return nameOf(kJobNames, s); }

std::optional<ScanState> parseScanState(std::string_view n) { return parse<ScanState>(kScanNames, n); }
std::optional<MapState> parseMapState(std::string_view n) { return parse<MapState>(kMapNames, n); }
std::optional<JobState> parseJobState(std::string_view n) { return parse<JobState>(kJobNames, n); }

const std::array<ScanState, 3>& allScanStates() {
  static constexpr std::array<ScanState, 3> all = {ScanState::indexing, ScanState::ready, ScanState::invalid};
  static_assert(all.size() == kScanNames.size() && static_cast<std::size_t>(ScanState::invalid) + 1 == all.size());
  return all;
}

const std::array<MapState, 5>& allMapStates() {
  static constexpr std::array<MapState, 5> all = {MapState::building, MapState::ready, MapState::failed,
                                                  MapState::canceled, MapState::invalid};
  static_assert(all.size() == kMapNames.size() && static_cast<std::size_t>(MapState::invalid) + 1 == all.size());
  return all;
}

const std::array<JobState, 6>& allJobStates() {
  static constexpr std::array<JobState, 6> all = {JobState::queued,    JobState::executing, JobState::canceling,
                                                  JobState::succeeded, JobState::failed,    JobState::canceled};
  static_assert(all.size() == kJobNames.size() && static_cast<std::size_t>(JobState::canceled) + 1 == all.size());
  return all;
}

bool isTerminal(ScanState s) { return s != ScanState::indexing; }
bool isTerminal(MapState s) { return s != MapState::building; }
bool isTerminal(JobState s) {
  return s == JobState::succeeded || s == JobState::failed || s == JobState::canceled;
}

}  // namespace okrobot
