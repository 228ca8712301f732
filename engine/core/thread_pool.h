#pragma once
/// Engine thread pool: a fixed set of workers over a bounded-by-caller FIFO queue, with
/// cooperative cancellation (StopToken) and progress reporting (Progress). Engine work runs
/// here, never on the server's I/O threads.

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
#include <vector>

namespace okrobot {

/// Shared cancellation flag. Cheap to copy; all copies see the same flag. Thread-safe.
class StopToken {
 public:
  StopToken() : flag_(std::make_shared<std::atomic<bool>>(false)) {}
  /// Ask the work holding this token to stop at its next check.
  void requestStop() const noexcept { flag_->store(true, std::memory_order_relaxed); }
  bool stopRequested() const noexcept { return flag_->load(std::memory_order_relaxed); }
  /// Throws Error(Code::canceled) when a stop was requested; call at safe points in long loops.
  void throwIfStopped() const;

 private:
  std::shared_ptr<std::atomic<bool>> flag_;
};

/// Progress sink for long work: `fraction` in 0..1 and a short human-readable stage name.
/// The callback may be called from any worker thread; it must be cheap and thread-safe.
struct Progress {
  std::function<void(double fraction, const std::string& stage)> report;
  StopToken stop;

  void operator()(double fraction, const std::string& stage) const {
    if (report) report(fraction, stage);
  }
};

/// Fixed-size worker pool. Destruction drains nothing: it requests stop of queued tasks (they
/// are dropped) and joins the workers after their current task. Thread-safe.
class ThreadPool {
 public:
  /// `threads` == 0 means one per hardware core.
  explicit ThreadPool(std::size_t threads = 0);
  ~ThreadPool();
  ThreadPool(const ThreadPool&) = delete;
  ThreadPool& operator=(const ThreadPool&) = delete;

  /// Queue `task`; it runs on a worker. Exceptions escaping it are logged and swallowed
  /// (use submit() to get them back).
  void post(std::function<void()> task);

  /// Queue `fn` and get its result (or its exception) through a future.
  template <class Fn>
  auto submit(Fn fn) -> std::future<decltype(fn())> {
    using R = decltype(fn());
    auto task = std::make_shared<std::packaged_task<R()>>(std::move(fn));
    auto future = task->get_future();
    post([task] { (*task)(); });
    return future;
  }

  /// Run fn(i) for i in [0, n) across the workers and the calling thread; rethrows the first
  /// exception. Safe to call from a worker (the caller helps instead of blocking).
  void parallelFor(std::size_t n, const std::function<void(std::size_t)>& fn);

  std::size_t threadCount() const noexcept { return workers_.size(); }
  /// Tasks waiting for a worker (not counting running ones).
  std::size_t queueDepth() const;
  /// Tasks currently running.
  std::size_t busy() const noexcept { return busy_.load(); }

 private:
  void workerLoop();
  bool runOne(std::unique_lock<std::mutex>& lock);

  mutable std::mutex mutex_;
  std::condition_variable wake_;
  std::deque<std::function<void()>> queue_;
  std::vector<std::thread> workers_;
  std::atomic<std::size_t> busy_{0};
  bool stopping_ = false;
};

}  // namespace okrobot
