#include "hal/clock.h"

#include <chrono>
#include <thread>

namespace seamhead::hal {

TimeNs SteadyClock::DoNow() const {
  return static_cast<TimeNs>(
      std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now().time_since_epoch())
          .count());
}

void SteadyClock::DoSleepUntil(TimeNs t) {
  const TimeNs now = DoNow();
  if (t > now) std::this_thread::sleep_for(std::chrono::nanoseconds(t - now));
}

}  // namespace seamhead::hal
