#include "engine/core/thread_pool.h"

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <set>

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
