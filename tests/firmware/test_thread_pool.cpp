// The worker pool: every task index runs exactly once per Run(), on more
// than one thread, over many runs; Run() returns only when all are done.
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <mutex>
#include <set>
#include <thread>
#include <vector>

#include "firmware/engine/thread_pool.h"

namespace seamhead::test_thread_pool {
namespace {

struct Tally {
  std::vector<std::atomic<int>> hits;
  std::mutex mu;
  std::set<std::thread::id> threads;
  bool wait_for_company = false;  // the first task waits (up to 5 s) until another thread runs one
  std::atomic<bool> waited{false};
  explicit Tally(int n) : hits(n) {}
  std::size_t Threads() {
    std::lock_guard<std::mutex> lock(mu);
    return threads.size();
  }
  static void Task(void* self, int i) {
    Tally* t = static_cast<Tally*>(self);
    t->hits[i].fetch_add(1);
    volatile double x = 0;
    for (int k = 0; k < 20000; ++k) x = x + k;
    {
      std::lock_guard<std::mutex> lock(t->mu);
      t->threads.insert(std::this_thread::get_id());
    }
    // Whether the work spreads must not depend on the scheduler's timing (the
    // CI host runs another test on the other core): the first task holds its
    // thread until a second one has taken a task. A pool that runs everything
    // on one thread makes it wait the full 5 s and the test fail.
    if (t->wait_for_company && !t->waited.exchange(true)) {
      const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(5);
      while (t->Threads() < 2 && std::chrono::steady_clock::now() < until)
        std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
  }
};

TEST(ThreadPool, EveryIndexRunsExactlyOnceAcrossThreads) {
  fw::ThreadPool pool(3);
  EXPECT_EQ(pool.concurrency(), 3);
  for (int run = 0; run < 200; ++run) {
    const int n = 1 + run % 37;
    Tally t(n);
    pool.Run(n, Tally::Task, &t);
    for (int i = 0; i < n; ++i) ASSERT_EQ(t.hits[i].load(), 1) << "run " << run << " index " << i;
  }
  Tally big(64);
  big.wait_for_company = true;
  pool.Run(64, Tally::Task, &big);
  for (int i = 0; i < 64; ++i) ASSERT_EQ(big.hits[i].load(), 1) << "index " << i;
  EXPECT_GE(big.threads.size(), 2u) << "the work did not spread over the workers";
}

TEST(ThreadPool, OneThreadRunsInlineInOrder) {
  fw::ThreadPool pool(1);
  EXPECT_EQ(pool.concurrency(), 1);
  std::vector<int> order;
  auto fn = [](void* self, int i) { static_cast<std::vector<int>*>(self)->push_back(i); };
  pool.Run(5, fn, &order);
  EXPECT_EQ(order, (std::vector<int>{0, 1, 2, 3, 4}));
  pool.Run(0, fn, &order);
  EXPECT_EQ(order.size(), 5u);
}

}  // namespace
}  // namespace seamhead::test_thread_pool
