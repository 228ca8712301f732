#include "engine/core/stop_token.h"

#include <atomic>
#include <utility>

#include "engine/core/error.h"

namespace okrobot {

struct StopToken::State {
  std::atomic<bool> requested{false};
  // Fixed at construction (parents never change and deadlines never move), so polling needs no
  // lock: the flags to check (this token's and every ancestor's) and the nearest deadline of the
  // whole chain. Polling reads the clock only when some deadline applies.
  std::vector<std::shared_ptr<const State>> ancestors;
  std::optional<Clock::time_point> deadline;
};

StopToken::StopToken() : state_(std::make_shared<State>()) {}

std::shared_ptr<StopToken::State> StopToken::derive(std::initializer_list<const StopToken*> parents,
                                                    std::optional<Clock::time_point> deadline) {
  auto state = std::make_shared<State>();
  state->deadline = deadline;
  for (const StopToken* parent : parents) {
    const auto& p = parent->state_;
    auto add = [&](const std::shared_ptr<const State>& s) {
      for (const auto& have : state->ancestors)
        if (have == s) return;
      state->ancestors.push_back(s);
    };
    add(p);
    for (const auto& a : p->ancestors) add(a);
    if (p->deadline && (!state->deadline || *p->deadline < *state->deadline)) state->deadline = p->deadline;
  }
  return state;
}

StopToken StopToken::withDeadline(const StopToken& parent, double seconds) {
  const auto span = std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(seconds));
  return StopToken(derive({&parent}, Clock::now() + span));
}

StopToken StopToken::withDeadline(double seconds) {
  const auto span = std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(seconds));
  return StopToken(derive({}, Clock::now() + span));
}

StopToken StopToken::anyOf(const StopToken& a, const StopToken& b) {
  return StopToken(derive({&a, &b}, std::nullopt));
}

void StopToken::requestStop() const noexcept { state_->requested.store(true, std::memory_order_release); }

StopReason StopToken::reason() const noexcept {
  if (state_->requested.load(std::memory_order_acquire)) return StopReason::requested;
  for (const auto& a : state_->ancestors)
    if (a->requested.load(std::memory_order_acquire)) return StopReason::requested;
  if (state_->deadline && Clock::now() >= *state_->deadline) return StopReason::deadline;
  return StopReason::none;
}

std::optional<double> StopToken::secondsLeft() const noexcept {
  if (!state_->deadline) return std::nullopt;
  return std::chrono::duration<double>(*state_->deadline - Clock::now()).count();
}

void StopToken::throwIfStopped() const {
  switch (reason()) {
    case StopReason::none: return;
    case StopReason::requested: throw Error(Code::canceled, "canceled");
    case StopReason::deadline: throw Error(Code::timeout, "deadline passed");
  }
}

}  // namespace okrobot
