#include "engine/core/serial_executor.h"

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <mutex>
#include <thread>
#include <vector>

#include "engine/core/error.h"

namespace okrobot {
namespace {

using namespace std::chrono_literals;

TEST(SerialExecutor, RunsTasksOneAtATimeInOrder) {
  SerialExecutor exec(64);
  std::mutex m;
  std::vector<int> order;
  std::atomic<int> concurrent{0};
  std::atomic<bool> overlapped{false};
  std::vector<std::future<void>> done;
  for (int i = 0; i < 20; ++i) {
    done.push_back(exec.submit([&, i] {
      if (concurrent.fetch_add(1) != 0) overlapped = true;
      std::this_thread::sleep_for(200us);
      {
        std::lock_guard lock(m);
        order.push_back(i);
      }
      concurrent.fetch_sub(1);
    }));
  }
  for (auto& f : done) f.get();
  EXPECT_FALSE(overlapped.load());
  std::vector<int> expected(20);
  for (int i = 0; i < 20; ++i) expected[i] = i;
  EXPECT_EQ(order, expected);
}

TEST(SerialExecutor, DoesNotBlockTheEnginePool) {
  // A "job" blocking on the robot executor leaves the engine pool free.
  SerialExecutor robot;
  ThreadPool engine(1);
  std::promise<void> release;
  auto gate = release.get_future().share();
  auto job = robot.submit([gate] { gate.wait(); });
  EXPECT_EQ(engine.submit([] { return 7; }).get(), 7);
  release.set_value();
  job.get();
}

TEST(SerialExecutor, BoundedQueueAndShutdownCancelsTheRunningTask) {
  SerialExecutor exec(2);
  std::promise<void> started;
  std::atomic<bool> saw_stop{false};
  exec.post(
      [&](const StopToken& stop) {
        started.set_value();
        while (!stop.stopRequested()) std::this_thread::sleep_for(1ms);
        saw_stop = true;
      },
      StopToken());
  started.get_future().wait();
  EXPECT_TRUE(exec.tryPost([] {}));
  EXPECT_TRUE(exec.tryPost([] {}));
  EXPECT_FALSE(exec.tryPost([] {}));
  EXPECT_EQ(exec.queueDepth(), 2u);
  EXPECT_EQ(exec.busy(), 1u);
  try {
    exec.post([] {});
    FAIL() << "expected overloaded";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), Code::overloaded);
  }
  exec.shutdown();
  EXPECT_TRUE(saw_stop.load());
  EXPECT_EQ(exec.queueDepth(), 0u);
}

}  // namespace
}  // namespace okrobot
