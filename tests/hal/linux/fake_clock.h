// A manual hal::Clock for tests: time moves only when someone sleeps on it
// (or a fake kernel waits on it), so timeouts are exact and never hang.
#pragma once

#include "hal/clock.h"

namespace seamhead::testing {

class ManualClock final : public hal::Clock {
 public:
  explicit ManualClock(hal::TimeNs start = 1000 * hal::kNsPerMs) : now_(start) {}
  void Advance(hal::TimeNs ns) { now_ += ns; }
  void Set(hal::TimeNs t) {
    if (t > now_) now_ = t;
  }

 private:
  hal::TimeNs DoNow() const override { return now_; }
  void DoSleepUntil(hal::TimeNs t) override { Set(t); }
  hal::TimeNs now_;
};

}  // namespace seamhead::testing
