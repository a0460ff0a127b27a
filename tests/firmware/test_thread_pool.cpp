// The worker pool: every task index runs exactly once per Run(), on more
// than one thread, over many runs; Run() returns only when all are done.
#include <gtest/gtest.h>

#include <atomic>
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
  explicit Tally(int n) : hits(n) {}
  static void Task(void* self, int i) {
    Tally* t = static_cast<Tally*>(self);
    t->hits[i].fetch_add(1);
    volatile double x = 0;
    for (int k = 0; k < 20000; ++k) x = x + k;  // enough work that several threads take part
    std::lock_guard<std::mutex> lock(t->mu);
    t->threads.insert(std::this_thread::get_id());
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
  pool.Run(64, Tally::Task, &big);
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
