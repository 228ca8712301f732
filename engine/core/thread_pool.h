#pragma once
/// Engine thread pool: a fixed set of workers over a bounded FIFO queue, with cooperative
/// cancellation (StopToken) and progress reporting (Progress). Engine work runs here, never on
/// the server's I/O threads.

#include <atomic>
#include <condition_variable>
#include <cstddef>
#include <deque>
#include <functional>
#include <future>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <type_traits>
#include <vector>

#include "engine/core/stop_token.h"

namespace okrobot {

/// Progress sink for long work: `fraction` in 0..1 and a short human-readable stage name.
/// The callback may be called from any worker thread; it must be cheap and thread-safe.
struct Progress {
  std::function<void(double fraction, const std::string& stage)> report;
  StopToken stop;

  void operator()(double fraction, const std::string& stage) const {
    if (report) report(fraction, stage);
  }
};

/// Fixed-size worker pool with a bounded queue. Every task runs with a StopToken that stops when
/// the caller's token stops or when the pool shuts down. Thread-safe.
class ThreadPool {
 public:
  /// Default for `queue_limit` (config key engine.queue_limit).
  static constexpr std::size_t kDefaultQueueLimit = 256;

  /// A task that can see its stop token (the caller's token combined with the pool's shutdown).
  using StoppableTask = std::function<void(const StopToken&)>;

  /// `threads` == 0 means one per hardware core. `queue_limit` (>= 1) is the most tasks that
  /// may wait for a worker; posting beyond it is refused (tryPost) or throws (post).
  explicit ThreadPool(std::size_t threads = 0, std::size_t queue_limit = kDefaultQueueLimit);
  /// Calls shutdown().
  ~ThreadPool();
  ThreadPool(const ThreadPool&) = delete;
  ThreadPool& operator=(const ThreadPool&) = delete;

  /// Queue `task`; it runs on a worker. Exceptions escaping it are logged and swallowed
  /// (use submit() to get them back). Throws Error(Code::overloaded) when the queue is full.
  /// After shutdown() the task is dropped (logged at debug level).
  void post(std::function<void()> task);
  /// Same, for a task that polls its token; it stops when `stop` (if given) or the pool stops.
  void post(StoppableTask task);
  void post(StoppableTask task, const StopToken& stop);

  /// Like post, but returns false instead of throwing when the queue is full or the pool is
  /// shut down (the server answers 503 with Retry-After).
  bool tryPost(std::function<void()> task);
  bool tryPost(StoppableTask task);
  bool tryPost(StoppableTask task, const StopToken& stop);

  /// Queue `fn` (callable as fn() or fn(const StopToken&)) and get its result (or its exception)
  /// through a future. Throws Error(Code::overloaded) when the queue is full; a task dropped by
  /// shutdown() leaves the future with std::future_error (broken_promise).
  template <class Fn>
  auto submit(Fn fn) {
    return submitWith(std::move(fn), nullptr);
  }
  template <class Fn>
  auto submit(Fn fn, const StopToken& stop) {
    return submitWith(std::move(fn), &stop);
  }

  /// Run fn(i, worker) for i in [0, n) across the workers and the calling thread; `worker` is in
  /// [0, threadCount()] (threadCount() is the calling thread when it is not one of this pool's
  /// workers) and no two threads use the same `worker` at the same time within one call, so
  /// per-worker accumulators of size threadCount() + 1 need no locks. Indices not yet started
  /// when `stop` (or the pool) stops are skipped and the call then throws as
  /// StopToken::throwIfStopped does; otherwise rethrows the first exception of `fn`. Safe to call
  /// from a worker (the caller helps instead of blocking); never blocked by a full queue.
  void parallelFor(std::size_t n, const std::function<void(std::size_t i, std::size_t worker)>& fn,
                   const StopToken& stop);
  /// Same without a caller token (still stops at pool shutdown).
  void parallelFor(std::size_t n, const std::function<void(std::size_t i, std::size_t worker)>& fn);
  /// The single-index form: fn(i).
  void parallelFor(std::size_t n, const std::function<void(std::size_t)>& fn);

  /// Request stop of every running and queued task, drop the queued ones (their futures see
  /// broken_promise), and join the workers after their current task. Idempotent; must not be
  /// called from one of this pool's workers (throws Error(Code::internal)).
  void shutdown();

  std::size_t threadCount() const noexcept { return worker_count_; }
  /// Number of per-worker slots parallelFor may use: threadCount() + 1.
  std::size_t workerSlots() const noexcept { return worker_count_ + 1; }
  std::size_t queueLimit() const noexcept { return queue_limit_; }
  /// Tasks waiting for a worker (not counting running ones).
  std::size_t queueDepth() const;
  /// Tasks currently running.
  std::size_t busy() const noexcept { return busy_.load(); }
  /// A token that stops when the pool shuts down (for work that outlives one task).
  const StopToken& stopToken() const noexcept { return stop_; }

 private:
  template <class Fn>
  auto submitWith(Fn fn, const StopToken* stop) {
    auto queue = [this, stop](StoppableTask t) { stop ? post(std::move(t), *stop) : post(std::move(t)); };
    if constexpr (std::is_invocable_v<Fn&, const StopToken&>) {
      using R = std::invoke_result_t<Fn&, const StopToken&>;
      auto task = std::make_shared<std::packaged_task<R(const StopToken&)>>(std::move(fn));
      auto future = task->get_future();
      queue([task](const StopToken& s) { (*task)(s); });
      return future;
    } else {
      using R = std::invoke_result_t<Fn&>;
      auto task = std::make_shared<std::packaged_task<R()>>(std::move(fn));
      auto future = task->get_future();
      queue([task](const StopToken&) { (*task)(); });
      return future;
    }
  }

  struct Queued {
    std::function<void()> plain;  // set for post(function<void()>): no wrapper allocation
    StoppableTask task;           // set otherwise
    StopToken stop;
  };
  enum class Push { queued, full, stopped };
  /// Queue `task` with `stop` as its token as given (callers combine with stop_ first).
  Push push(Queued item);
  void postOrThrow(Push result);
  void workerLoop(std::size_t index);
  /// This thread's worker index in this pool, or threadCount() when it is not one of ours.
  std::size_t currentWorker() const noexcept;

  const std::size_t worker_count_;
  const std::size_t queue_limit_;
  const StopToken stop_;
  mutable std::mutex mutex_;
  std::condition_variable wake_;
  std::deque<Queued> queue_;
  std::vector<std::thread> workers_;
  std::atomic<std::size_t> busy_{0};
  bool stopping_ = false;
  std::once_flag joined_;
};

}  // namespace okrobot
