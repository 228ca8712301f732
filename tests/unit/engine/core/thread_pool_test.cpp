#include "engine/core/thread_pool.h"

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <memory>
#include <set>
#include <thread>

#include "engine/core/error.h"

namespace okrobot {
namespace {

TEST(ThreadPool, RunsTasksOnWorkersNotTheCaller) {
  ThreadPool pool(2);
  EXPECT_EQ(pool.threadCount(), 2u);
  const auto caller = std::this_thread::get_id();
  auto worker = pool.submit([] { return std::this_thread::get_id(); }).get();
  EXPECT_NE(worker, caller);
}

TEST(ThreadPool, SubmitReturnsValuesAndExceptions) {
  ThreadPool pool(2);
  EXPECT_EQ(pool.submit([] { return 6 * 7; }).get(), 42);
  auto failing = pool.submit([]() -> int { throw Error(Code::corrupt_input, "bad"); });
  try {
    failing.get();
    FAIL() << "expected an exception";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), Code::corrupt_input);
  }
}

TEST(ThreadPool, StopTokenCancelsLongWork) {
  ThreadPool pool(2);
  StopToken stop;
  std::atomic<int> iterations{0};
  auto work = pool.submit([&] {
    for (;;) {
      stop.throwIfStopped();
      ++iterations;
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
  });
  while (iterations.load() < 3) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  StopToken copy = stop;  // copies share the flag
  copy.requestStop();
  try {
    work.get();
    FAIL() << "expected canceled";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), Code::canceled);
  }
  EXPECT_TRUE(stop.stopRequested());
}

TEST(ThreadPool, ProgressReportsFromWorkers) {
  ThreadPool pool(2);
  std::mutex m;
  std::vector<double> seen;
  Progress progress{[&](double f, const std::string& stage) {
                      std::lock_guard lock(m);
                      seen.push_back(f);
                      EXPECT_EQ(stage, "step");
                    },
                    {}};
  pool.submit([&] {
        for (int i = 1; i <= 4; ++i) progress(i / 4.0, "step");
      })
      .get();
  EXPECT_EQ(seen, (std::vector<double>{0.25, 0.5, 0.75, 1.0}));
}

TEST(ThreadPool, ParallelForCoversEveryIndexOnceEvenFromAWorker) {
  ThreadPool pool(2);
  std::vector<std::atomic<int>> hits(1000);
  pool.parallelFor(hits.size(), [&](std::size_t i) { ++hits[i]; });
  for (auto& h : hits) EXPECT_EQ(h.load(), 1);
  // Nested use from inside a worker must not deadlock even with every worker busy.
  auto nested = pool.submit([&] {
    std::atomic<int> sum{0};
    pool.parallelFor(100, [&](std::size_t i) { sum += static_cast<int>(i); });
    return sum.load();
  });
  auto nested2 = pool.submit([&] {
    std::atomic<int> sum{0};
    pool.parallelFor(100, [&](std::size_t i) { sum += static_cast<int>(i); });
    return sum.load();
  });
  EXPECT_EQ(nested.get(), 4950);
  EXPECT_EQ(nested2.get(), 4950);
}

TEST(ThreadPool, ParallelForRethrows) {
  ThreadPool pool(2);
  EXPECT_THROW(pool.parallelFor(50, [](std::size_t i) {
    if (i == 17) throw Error(Code::internal, "boom");
  }), Error);
}

TEST(ThreadPool, QueueDepthCountsWaitingTasks) {
  ThreadPool pool(1);
  std::promise<void> release;
  auto gate = release.get_future().share();
  pool.post([gate] { gate.wait(); });
  for (int i = 0; i < 5; ++i) pool.post([] {});
  std::this_thread::sleep_for(std::chrono::milliseconds(20));
  EXPECT_EQ(pool.queueDepth(), 5u);
  EXPECT_EQ(pool.busy(), 1u);
  release.set_value();
}

}  // namespace
}  // namespace okrobot

namespace okrobot {
namespace {

using namespace std::chrono_literals;

TEST(ThreadPoolShutdown, CancelsRunningTasksAndDropsQueuedOnes) {
  auto pool = std::make_unique<ThreadPool>(2);
  std::atomic<int> running{0};
  std::atomic<int> stopped_cleanly{0};
  for (int i = 0; i < 2; ++i) {
    pool->post(
        [&](const StopToken& stop) {
          ++running;
          while (!stop.stopRequested()) std::this_thread::sleep_for(1ms);
          ++stopped_cleanly;
        },
        StopToken());
  }
  std::atomic<int> queued_ran{0};
  auto queued = pool->submit([&] { ++queued_ran; });
  const auto t0 = std::chrono::steady_clock::now();
  while (running.load() < 2) {
    ASSERT_LT(std::chrono::steady_clock::now() - t0, 5s) << "workers never started";
    std::this_thread::sleep_for(1ms);
  }
  pool->shutdown();  // would hang forever if the running tasks' tokens were not stopped
  EXPECT_EQ(stopped_cleanly.load(), 2);
  EXPECT_EQ(queued_ran.load(), 0);
  EXPECT_THROW(queued.get(), std::future_error);  // dropped: broken promise
  EXPECT_TRUE(pool->stopToken().stopRequested());
  EXPECT_FALSE(pool->tryPost([] {}));
  EXPECT_NO_THROW(pool->post([] {}));  // dropped, not an error
  pool->shutdown();                     // idempotent
  pool.reset();                         // destructor after shutdown is fine
}

TEST(ThreadPoolShutdown, DestructorStopsTasksThatPollTheirToken) {
  std::atomic<bool> saw_stop{false};
  {
    ThreadPool pool(1);
    std::promise<void> started;
    pool.post(
        [&](const StopToken& stop) {
          started.set_value();
          while (!stop.stopRequested()) std::this_thread::sleep_for(1ms);
          saw_stop = true;
        },
        StopToken());
    started.get_future().wait();
  }
  EXPECT_TRUE(saw_stop.load());
}

TEST(ThreadPoolShutdown, ShutdownFromAWorkerIsRefused) {
  ThreadPool pool(1);
  auto f = pool.submit([&] { pool.shutdown(); });
  try {
    f.get();
    FAIL() << "expected internal";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), Code::internal);
  }
}

TEST(ThreadPoolTasks, TaskTokenCombinesCallerTokenAndPool) {
  ThreadPool pool(1);
  StopToken caller;
  auto f = pool.submit(
      [](const StopToken& stop) {
        while (!stop.stopRequested()) std::this_thread::sleep_for(1ms);
        return stop.reason();
      },
      caller);
  std::this_thread::sleep_for(10ms);
  caller.requestStop();
  EXPECT_EQ(f.get(), StopReason::requested);
  EXPECT_FALSE(pool.stopToken().stopRequested());
  // A deadline token works the same way: the task stops by itself.
  auto g = pool.submit(
      [](const StopToken& stop) {
        while (!stop.stopRequested()) std::this_thread::sleep_for(1ms);
        return stop.reason();
      },
      StopToken::withDeadline(0.02));
  EXPECT_EQ(g.get(), StopReason::deadline);
}

TEST(ThreadPoolQueue, FullQueueIsRefused) {
  ThreadPool pool(1, 3);
  EXPECT_EQ(pool.queueLimit(), 3u);
  std::promise<void> release;
  auto gate = release.get_future().share();
  std::promise<void> started;
  pool.post([gate, &started] {
    started.set_value();
    gate.wait();
  });
  started.get_future().wait();  // the worker holds the gate task; the queue is empty
  EXPECT_TRUE(pool.tryPost([] {}));
  EXPECT_TRUE(pool.tryPost([] {}));
  EXPECT_NO_THROW(pool.post([] {}));
  EXPECT_EQ(pool.queueDepth(), 3u);
  EXPECT_FALSE(pool.tryPost([] {}));
  try {
    pool.post([] {});
    FAIL() << "expected overloaded";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), Code::overloaded);
    EXPECT_EQ(httpStatusFor(e.code()), 503);
  }
  EXPECT_THROW(pool.submit([] { return 1; }), Error);
  // parallelFor is never refused: the caller does the work itself.
  std::atomic<int> sum{0};
  pool.parallelFor(10, [&](std::size_t i) { sum += static_cast<int>(i); });
  EXPECT_EQ(sum.load(), 45);
  release.set_value();
  EXPECT_THROW(ThreadPool(1, 0), Error);
}

TEST(ThreadPoolParallelFor, WorkerIndexIsInRangeAndExclusive) {
  ThreadPool pool(3);
  EXPECT_EQ(pool.workerSlots(), 4u);
  std::vector<std::atomic<int>> in_use(pool.workerSlots());
  std::vector<long> per_worker(pool.workerSlots(), 0);  // no lock: each slot has one user at a time
  std::atomic<bool> out_of_range{false};
  std::atomic<bool> shared_slot{false};
  pool.parallelFor(
      2000,
      [&](std::size_t i, std::size_t worker) {
        if (worker >= pool.workerSlots()) {
          out_of_range = true;
          return;
        }
        if (in_use[worker].fetch_add(1) != 0) shared_slot = true;
        per_worker[worker] += static_cast<long>(i);
        if (i % 100 == 0) std::this_thread::sleep_for(100us);
        in_use[worker].fetch_sub(1);
      },
      StopToken());
  EXPECT_FALSE(out_of_range.load());
  EXPECT_FALSE(shared_slot.load());
  long total = 0;
  for (long v : per_worker) total += v;
  EXPECT_EQ(total, 1999L * 2000 / 2);
  // A non-worker caller uses the last slot; a worker uses its own index.
  std::set<std::size_t> caller_slot;
  pool.parallelFor(1, [&](std::size_t, std::size_t w) { caller_slot.insert(w); });
  EXPECT_EQ(caller_slot, std::set<std::size_t>{3});
  auto from_worker = pool.submit([&] {
    std::size_t seen = 99;
    pool.parallelFor(1, [&](std::size_t, std::size_t w) { seen = w; });
    return seen;
  });
  EXPECT_LT(from_worker.get(), 3u);
}

TEST(ThreadPoolParallelFor, StopSkipsRemainingIndicesAndThrowsCanceled) {
  ThreadPool pool(2);
  StopToken stop;
  std::atomic<int> ran{0};
  try {
    pool.parallelFor(
        1000,
        [&](std::size_t i, std::size_t) {
          ++ran;
          if (i == 10) stop.requestStop();
          std::this_thread::sleep_for(100us);
        },
        stop);
    FAIL() << "expected canceled";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), Code::canceled);
  }
  EXPECT_LT(ran.load(), 1000);
  EXPECT_GE(ran.load(), 11);
}

TEST(ThreadPoolParallelFor, DeadlineThrowsTimeout) {
  ThreadPool pool(2);
  std::atomic<int> ran{0};
  try {
    pool.parallelFor(
        100000, [&](std::size_t, std::size_t) {
          ++ran;
          std::this_thread::sleep_for(1ms);
        },
        StopToken::withDeadline(0.05));
    FAIL() << "expected timeout";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), Code::timeout);
  }
  EXPECT_LT(ran.load(), 100000);
}

}  // namespace
}  // namespace okrobot
