// A manual clock for tests: time moves only when a test advances it or when
// code sleeps on it, so deadlines pass without anybody sleeping.
#pragma once

#include "hal/clock.h"

namespace seamhead::mock {

class ManualClock final : public hal::Clock {
 public:
  explicit ManualClock(hal::TimeNs start = 1'000'000'000) : now_(start) {}
  void Advance(hal::TimeNs ns) { now_ += ns; }
  int sleeps() const { return sleeps_; }

 private:
  hal::TimeNs DoNow() const override { return now_; }
  void DoSleepUntil(hal::TimeNs t) override {
    ++sleeps_;
    if (t > now_) now_ = t;
  }
  hal::TimeNs now_;
  int sleeps_ = 0;
};

}  // namespace seamhead::mock
