// Where parallel work runs. Algorithms split their work into independent
// tasks and hand them to an Executor; the firmware decides whether that is
// the calling thread or a pool of workers created at start-up.
#pragma once

namespace seamhead {

class Executor {
 public:
  virtual ~Executor() = default;
  // Runs fn(context, i) for every i in [0, count), possibly concurrently, and
  // returns when all have finished. Must not allocate.
  virtual void Run(int count, void (*fn)(void* context, int index), void* context) = 0;
  // How many tasks can usefully run at once.
  virtual int concurrency() const = 0;
};

// Runs every task on the calling thread, in order.
class SerialExecutor final : public Executor {
 public:
  void Run(int count, void (*fn)(void*, int), void* context) override {
    for (int i = 0; i < count; ++i) fn(context, i);
  }
  int concurrency() const override { return 1; }
};

}  // namespace seamhead
