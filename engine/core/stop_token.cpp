#include "engine/core/stop_token.h"

#include <atomic>

#include "engine/core/error.h"

namespace okrobot {

struct StopToken::State {
  std::atomic<bool> requested{false};
  std::optional<Clock::time_point> deadline;
  // Parents are immutable once the token exists, so reading them needs no lock. Chains are short
  // (a task token over the pool's, maybe a deadline on top), so polling walks them directly.
  std::vector<std::shared_ptr<const State>> parents;
};

namespace {

StopReason reasonOf(const StopToken::Clock::time_point now, const auto& state) {
  if (state.requested.load(std::memory_order_acquire)) return StopReason::requested;
  StopReason found = StopReason::none;
  for (const auto& parent : state.parents) {
    const StopReason r = reasonOf(now, *parent);
    if (r == StopReason::requested) return r;
    if (r == StopReason::deadline) found = r;
  }
  if (found == StopReason::none && state.deadline && now >= *state.deadline) found = StopReason::deadline;
  return found;
}

std::optional<StopToken::Clock::time_point> nearestDeadline(const auto& state) {
  std::optional<StopToken::Clock::time_point> best = state.deadline;
  for (const auto& parent : state.parents) {
    const auto d = nearestDeadline(*parent);
    if (d && (!best || *d < *best)) best = d;
  }
  return best;
}

}  // namespace

StopToken::StopToken() : state_(std::make_shared<State>()) {}

StopToken StopToken::withDeadline(const StopToken& parent, double seconds) {
  auto state = std::make_shared<State>();
  state->parents.push_back(parent.state_);
  const auto span = std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(seconds));
  state->deadline = Clock::now() + span;
  return StopToken(std::move(state));
}

StopToken StopToken::withDeadline(double seconds) {
  StopToken token = withDeadline(StopToken(), seconds);
  token.state_->parents.clear();  // the fresh parent can never be stopped; drop it
  return token;
}

StopToken StopToken::anyOf(const StopToken& a, const StopToken& b) {
  auto state = std::make_shared<State>();
  state->parents = {a.state_, b.state_};
  return StopToken(std::move(state));
}

void StopToken::requestStop() const noexcept { state_->requested.store(true, std::memory_order_release); }

StopReason StopToken::reason() const noexcept { return reasonOf(Clock::now(), *state_); }

std::optional<double> StopToken::secondsLeft() const noexcept {
  const auto deadline = nearestDeadline(*state_);
  if (!deadline) return std::nullopt;
  return std::chrono::duration<double>(*deadline - Clock::now()).count();
}

void StopToken::throwIfStopped() const {
  switch (reason()) {
    case StopReason::none: return;
    case StopReason::requested: throw Error(Code::canceled, "canceled");
    case StopReason::deadline: throw Error(Code::timeout, "deadline passed");
  }
}

}  // namespace okrobot
