#pragma once
/// Cooperative cancellation for long engine work, modelled on OMPL's PlannerTerminationCondition:
/// a token says "stop now" when someone asked it to, when any token it was derived from says so,
/// or when its deadline has passed ("stop when canceled OR after 2 s").

#include <chrono>
#include <initializer_list>
#include <memory>
#include <optional>
#include <vector>

namespace okrobot {

/// Why a token reads as stopped.
enum class StopReason {
  none,       ///< not stopped
  requested,  ///< requestStop() on this token or on a parent
  deadline,   ///< this token's (or a parent's) deadline has passed
};

/// Shared cancellation state. Cheap to copy; all copies see the same state. Thread-safe: any
/// thread may request a stop or poll. A derived token (withDeadline, anyOf) stops when its
/// parents stop; stopping a derived token does not stop its parents.
class StopToken {
 public:
  using Clock = std::chrono::steady_clock;

  /// A fresh token that stops only when asked to.
  StopToken();

  /// A token that stops when `parent` stops or `seconds` (steady clock) from now, whichever
  /// comes first. `seconds` <= 0 means already expired.
  static StopToken withDeadline(const StopToken& parent, double seconds);
  /// Same with no parent: stops only on its own requestStop() or at the deadline.
  static StopToken withDeadline(double seconds);
  /// A token that stops when either `a` or `b` stops (or on its own requestStop()).
  static StopToken anyOf(const StopToken& a, const StopToken& b);

  /// Ask the work holding this token (and tokens derived from it) to stop at its next check.
  void requestStop() const noexcept;
  /// True once a stop was requested here or on a parent, or a deadline passed.
  bool stopRequested() const noexcept { return reason() != StopReason::none; }
  /// Why the token is stopped (a requested stop wins over a passed deadline).
  StopReason reason() const noexcept;
  /// Seconds until the nearest deadline of this token or its parents (negative once passed);
  /// nullopt when no deadline applies.
  std::optional<double> secondsLeft() const noexcept;
  /// Throws Error(Code::canceled) after a requested stop and Error(Code::timeout) after a passed
  /// deadline; call at safe points in long loops.
  void throwIfStopped() const;

 private:
  struct State;
  explicit StopToken(std::shared_ptr<State> state) : state_(std::move(state)) {}
  static std::shared_ptr<State> derive(std::initializer_list<const StopToken*> parents,
                                       std::optional<Clock::time_point> deadline);
  std::shared_ptr<State> state_;
};

}  // namespace okrobot
