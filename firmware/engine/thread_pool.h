// A fixed pool of worker threads created once at start-up; Run() hands out
// task indices and waits, without allocating.
#pragma once

#include <condition_variable>
#include <mutex>
#include <thread>
#include <vector>

#include "algo/core/executor.h"

namespace seamhead::fw {

class ThreadPool final : public Executor {
 public:
  // threads <= 0: one per hardware thread. The caller of Run() works too, so
  // threads - 1 workers are started.
  explicit ThreadPool(int threads = 0);
  ~ThreadPool() override;
  ThreadPool(const ThreadPool&) = delete;
  ThreadPool& operator=(const ThreadPool&) = delete;

  void Run(int count, void (*fn)(void*, int), void* context) override;
  int concurrency() const override { return static_cast<int>(workers_.size()) + 1; }

 private:
  void Work();
  void Drain();

  std::vector<std::thread> workers_;
  std::mutex mu_;
  std::condition_variable start_, done_;
  void (*fn_)(void*, int) = nullptr;
  void* ctx_ = nullptr;
  int count_ = 0, next_ = 0, finished_ = 0;
  unsigned generation_ = 0;
  bool stop_ = false;
};

}  // namespace seamhead::fw
