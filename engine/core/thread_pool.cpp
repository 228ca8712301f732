#include "engine/core/thread_pool.h"

#include <spdlog/spdlog.h>

#include <algorithm>

#include "engine/core/error.h"

namespace okrobot {

namespace {
// Which pool (if any) the current thread works for, and its index there.
thread_local const ThreadPool* tls_pool = nullptr;
thread_local std::size_t tls_worker_index = 0;
}  // namespace

ThreadPool::ThreadPool(std::size_t threads, std::size_t queue_limit)
    : worker_count_(threads == 0 ? std::max(1u, std::thread::hardware_concurrency()) : threads),
      queue_limit_(queue_limit) {
  if (queue_limit_ == 0) throw Error(Code::invalid_argument, "thread pool queue limit must be >= 1", "queue_limit");
  workers_.reserve(worker_count_);
  for (std::size_t i = 0; i < worker_count_; ++i) workers_.emplace_back([this, i] { workerLoop(i); });
}

ThreadPool::~ThreadPool() { shutdown(); }

void ThreadPool::shutdown() {
  if (tls_pool == this) throw Error(Code::internal, "ThreadPool::shutdown called from its own worker");
  std::deque<Queued> dropped;
  {
    std::lock_guard lock(mutex_);
    stopping_ = true;
    dropped.swap(queue_);
  }
  stop_.requestStop();
  wake_.notify_all();
  if (!dropped.empty()) spdlog::debug("engine pool shutting down: dropped {} queued task(s)", dropped.size());
  dropped.clear();  // outside the lock: destroying a packaged_task wakes its future's waiter
  std::call_once(joined_, [this] {
    for (auto& worker : workers_) worker.join();
  });
}

ThreadPool::Push ThreadPool::push(Queued item) {
  {
    std::lock_guard lock(mutex_);
    if (stopping_) return Push::stopped;
    if (queue_.size() >= queue_limit_) return Push::full;
    queue_.push_back(std::move(item));
  }
  wake_.notify_one();
  return Push::queued;
}

void ThreadPool::postOrThrow(Push result) {
  switch (result) {
    case Push::queued: return;
    case Push::stopped: spdlog::debug("engine pool is shut down: task dropped"); return;
    case Push::full:
      throw Error(Code::overloaded,
                  "engine queue is full (" + std::to_string(queue_limit_) + " tasks waiting); retry later");
  }
}

// A task without a caller token runs with the pool's own token: no allocation per post.
void ThreadPool::post(std::function<void()> task) {
  postOrThrow(push({std::move(task), {}, stop_}));
}

void ThreadPool::post(StoppableTask task) { postOrThrow(push({{}, std::move(task), stop_})); }

void ThreadPool::post(StoppableTask task, const StopToken& stop) {
  postOrThrow(push({{}, std::move(task), StopToken::anyOf(stop, stop_)}));
}

bool ThreadPool::tryPost(std::function<void()> task) {
  return push({std::move(task), {}, stop_}) == Push::queued;
}

bool ThreadPool::tryPost(StoppableTask task) { return push({{}, std::move(task), stop_}) == Push::queued; }

bool ThreadPool::tryPost(StoppableTask task, const StopToken& stop) {
  return push({{}, std::move(task), StopToken::anyOf(stop, stop_)}) == Push::queued;
}

std::size_t ThreadPool::queueDepth() const {
  std::lock_guard lock(mutex_);
  return queue_.size();
}

std::size_t ThreadPool::currentWorker() const noexcept {
  return tls_pool == this ? tls_worker_index : worker_count_;
}

void ThreadPool::workerLoop(std::size_t index) {
  tls_pool = this;
  tls_worker_index = index;
  std::unique_lock lock(mutex_);
  while (true) {
    wake_.wait(lock, [this] { return stopping_ || !queue_.empty(); });
    if (stopping_) return;
    Queued item = std::move(queue_.front());
    queue_.pop_front();
    lock.unlock();
    ++busy_;
    try {
      if (item.plain)
        item.plain();
      else
        item.task(item.stop);
    } catch (const Error& e) {
      if (e.code() == Code::canceled || e.code() == Code::timeout)
        spdlog::debug("engine task stopped: {}", e.what());
      else
        spdlog::error("engine task failed ({}): {}", codeName(e.code()), e.what());
    } catch (const std::exception& e) {
      spdlog::error("engine task failed: {}", e.what());
    } catch (...) {
      spdlog::error("engine task failed with a non-standard exception");
    }
    --busy_;
    item = {};  // release captures before taking the lock again
    lock.lock();
  }
}

void ThreadPool::parallelFor(std::size_t n, const std::function<void(std::size_t)>& fn) {
  parallelFor(n, [&fn](std::size_t i, std::size_t) { fn(i); }, stop_);
}

void ThreadPool::parallelFor(std::size_t n, const std::function<void(std::size_t, std::size_t)>& fn) {
  parallelFor(n, fn, stop_);
}

void ThreadPool::parallelFor(std::size_t n, const std::function<void(std::size_t, std::size_t)>& fn,
                             const StopToken& stop) {
  if (n == 0) return;
  struct Shared {
    std::atomic<std::size_t> next{0};
    std::atomic<std::size_t> done{0};
    std::mutex m;
    std::condition_variable cv;
    std::atomic<bool> failed{false};   // read without the lock; `error` only under it
    std::atomic<bool> skipped{false};  // an index was not run because of a stop
    std::exception_ptr error;
  };
  auto shared = std::make_shared<Shared>();
  const StopToken token = StopToken::anyOf(stop, stop_);  // one allocation per call, not per index
  // A helper queued but started only after the call returned finds no index left and never
  // touches `fn` (a reference to the caller's frame).
  auto drain = [this, shared, n, &fn, token] {
    const std::size_t worker = currentWorker();
    for (std::size_t i; (i = shared->next.fetch_add(1)) < n;) {
      try {
        if (token.stopRequested()) {
          shared->skipped = true;
        } else if (!shared->failed.load()) {
          fn(i, worker);
        }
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
  // too, so the loop finishes even if every worker is busy, the queue is full or the caller is a
  // worker; a helper the queue refuses is simply not needed.
  const std::size_t helpers = std::min(worker_count_, n - 1);
  for (std::size_t h = 0; h < helpers; ++h)
    if (push({drain, {}, stop_}) != Push::queued) break;
  drain();
  std::unique_lock lock(shared->m);
  shared->cv.wait(lock, [&] { return shared->done.load() == n; });
  if (shared->error) std::rethrow_exception(shared->error);
  if (shared->skipped) {
    token.throwIfStopped();
    throw Error(Code::canceled, "canceled");  // unreachable: a skip means the token stopped
  }
}

}  // namespace okrobot
