#pragma once
/// Lifecycle states of scans, maps and jobs, written once (OMPL's PlannerStatus + asString is the
/// model). The names are stable: they are the store's `state` column values, the `state` fields
/// of the JSON API and the event payloads, so renaming one is a schema and API change.

#include <array>
#include <optional>
#include <string_view>

namespace okrobot {

/// A scan file after upload: indexing (reader runs on the engine pool) -> ready | invalid.
enum class ScanState { indexing, ready, invalid };

/// A map build: building -> ready | failed | canceled; a ready map whose files are found corrupt
/// (or missing) at load becomes invalid, with the reason in its error.
enum class MapState { building, ready, failed, canceled, invalid };

/// A pick-and-drop job: queued -> executing -> succeeded | failed, or -> canceling -> canceled
/// (a queued job may go straight to canceled).
enum class JobState { queued, executing, canceling, succeeded, failed, canceled };

/// Stable snake_case name ("indexing", "building", "canceling", ...).
std::string_view toString(ScanState state);
std::string_view toString(MapState state);
std::string_view toString(JobState state);

/// The state with that exact name, or nullopt (names are case-sensitive).
std::optional<ScanState> parseScanState(std::string_view name);
std::optional<MapState> parseMapState(std::string_view name);
std::optional<JobState> parseJobState(std::string_view name);

/// Every value, in declaration order (for validation messages, metrics and tests).
const std::array<ScanState, 3>& allScanStates();
const std::array<MapState, 5>& allMapStates();
const std::array<JobState, 6>& allJobStates();

/// True for states nothing moves out of (ready/invalid, ready/failed/canceled,
/// succeeded/failed/canceled; maps: all but building).
bool isTerminal(ScanState state);
bool isTerminal(MapState state);
bool isTerminal(JobState state);

}  // namespace okrobot
