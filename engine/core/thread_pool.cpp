#include "engine/core/thread_pool.h"

#include <spdlog/spdlog.h>

#include "engine/core/error.h"

namespace okrobot {

void StopToken::throwIfStopped() const {
  if (stopRequested()) throw Error(Code::canceled, "canceled");
}

ThreadPool::ThreadPool(std::size_t threads) {
  if (threads == 0) threads = std::max(1u, std::thread::hardware_concurrency());
  workers_.reserve(threads);
  for (std::size_t i = 0; i < threads; ++i) workers_.emplace_back([this] { workerLoop(); });
}

ThreadPool::~ThreadPool() {
  {
    std::lock_guard lock(mutex_);
    stopping_ = true;
    queue_.clear();
  }
  wake_.notify_all();
  for (auto& worker : workers_) worker.join();
}

void ThreadPool::post(std::function<void()> task) {
  {
    std::lock_guard lock(mutex_);
    if (stopping_) return;
    queue_.push_back(std::move(task));
  }
  wake_.notify_one();
}

std::size_t ThreadPool::queueDepth() const {
  std::lock_guard lock(mutex_);
  return queue_.size();
}

bool ThreadPool::runOne(std::unique_lock<std::mutex>& lock) {
  if (queue_.empty()) return false;
  auto task = std::move(queue_.front());
  queue_.pop_front();
  lock.unlock();
  ++busy_;
  try {
    task();
  } catch (const std::exception& e) {
    spdlog::error("engine task failed: {}", e.what());
  } catch (...) {
    spdlog::error("engine task failed with a non-standard exception");
  }
  --busy_;
  lock.lock();
  return true;
}

void ThreadPool::workerLoop() {
  std::unique_lock lock(mutex_);
  while (true) {
    wake_.wait(lock, [this] { return stopping_ || !queue_.empty(); });
    if (stopping_) return;
    runOne(lock);
  }
}

void ThreadPool::parallelFor(std::size_t n, const std::function<void(std::size_t)>& fn) {
  if (n == 0) return;
  struct Shared {
    std::atomic<std::size_t> next{0};
    std::atomic<std::size_t> done{0};
    std::mutex m;
    std::condition_variable cv;
    std::atomic<bool> failed{false};  // read without the lock; `error` only under it
    std::exception_ptr error;
  };
  auto shared = std::make_shared<Shared>();
  auto drain = [shared, n, &fn] {
    for (std::size_t i; (i = shared->next.fetch_add(1)) < n;) {
      try {
        if (!shared->failed.load()) fn(i);
      } catch (...) {
        std::lock_guard lock(shared->m);
        if (!shared->error) shared->error = std::current_exception();
        shared->failed = true;
      }
      if (shared->done.fetch_add(1) + 1 == n) {
        std::lock_guard lock(shared->m);
        shared->cv.notify_all();
      }
    }
  };
  // Helpers: at most one per worker, each drains indices until none are left. The caller drains
  // too, so the loop finishes even if every worker is busy (or the caller is a worker).
  std::size_t helpers = std::min(workers_.size(), n - 1);
  for (std::size_t h = 0; h < helpers; ++h) post(drain);
  drain();
  std::unique_lock lock(shared->m);
  shared->cv.wait(lock, [&] { return shared->done.load() == n; });
  if (shared->error) std::rethrow_exception(shared->error);
}

}  // namespace okrobot
