#pragma once
/// One worker thread, first in first out: for long robot work (a pick-and-drop job blocks for
/// minutes in driveTo/runTrajectory) that must neither wait behind perception and mapping on the
/// engine pool nor make them wait. One robot, one job at a time.

#include <cstddef>
#include <functional>
#include <future>
#include <utility>

#include "engine/core/thread_pool.h"

namespace okrobot {

/// A bounded FIFO executor with exactly one worker. Every task gets a StopToken that stops when
/// the caller's token stops or at shutdown(). Thread-safe.
class SerialExecutor {
 public:
  static constexpr std::size_t kDefaultQueueLimit = 16;

  /// `queue_limit` (>= 1): tasks that may wait behind the running one.
  explicit SerialExecutor(std::size_t queue_limit = kDefaultQueueLimit) : pool_(1, queue_limit) {}

  /// Queue a task; throws Error(Code::overloaded) when the queue is full; dropped after shutdown.
  void post(std::function<void()> task) { pool_.post(std::move(task)); }
  void post(ThreadPool::StoppableTask task) { pool_.post(std::move(task)); }
  void post(ThreadPool::StoppableTask task, const StopToken& stop) { pool_.post(std::move(task), stop); }
  /// Like post, returning false when full or shut down.
  bool tryPost(std::function<void()> task) { return pool_.tryPost(std::move(task)); }
  bool tryPost(ThreadPool::StoppableTask task) { return pool_.tryPost(std::move(task)); }
  bool tryPost(ThreadPool::StoppableTask task, const StopToken& stop) { return pool_.tryPost(std::move(task), stop); }
  /// Queue fn() or fn(const StopToken&) (optionally also stopped by `stop`) and get its result
  /// through a future.
  template <class Fn>
  auto submit(Fn fn) {
    return pool_.submit(std::move(fn));
  }
  template <class Fn>
  auto submit(Fn fn, const StopToken& stop) {
    return pool_.submit(std::move(fn), stop);
  }

  /// Stop the running task (its token), drop the queued ones, join the worker. Idempotent; not
  /// from inside a task.
  void shutdown() { pool_.shutdown(); }

  /// Tasks waiting (not counting the running one).
  std::size_t queueDepth() const { return pool_.queueDepth(); }
  /// 1 while a task runs, else 0.
  std::size_t busy() const noexcept { return pool_.busy(); }
  std::size_t queueLimit() const noexcept { return pool_.queueLimit(); }

 private:
  ThreadPool pool_;  // one worker = FIFO order; parallelFor is deliberately not exposed
};

}  // namespace okrobot
