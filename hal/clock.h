// Monotonic time for the head: timestamps, deadlines and short waits. The
// engine and the backends take a Clock so that timeouts can be tested on a
// manual clock without sleeping. Times are ns on the monotonic clock.
#pragma once

#include <cstdint>

namespace seamhead::hal {

using TimeNs = std::uint64_t;

inline constexpr TimeNs kNsPerUs = 1000;
inline constexpr TimeNs kNsPerMs = 1000 * 1000;

class Clock {
 public:
  virtual ~Clock() = default;
  // Monotonic time, ns. Never goes backwards. Does not block.
  TimeNs Now() const { return DoNow(); }
  // Blocks until Now() >= t (returns at once if it already is).
  void SleepUntil(TimeNs t) { DoSleepUntil(t); }
  void SleepFor(TimeNs ns) { SleepUntil(Now() + ns); }
  // The deadline `ms` from now.
  TimeNs DeadlineIn(int ms) const { return Now() + static_cast<TimeNs>(ms < 0 ? 0 : ms) * kNsPerMs; }

 private:
  virtual TimeNs DoNow() const = 0;
  virtual void DoSleepUntil(TimeNs t) = 0;
};

// CLOCK_MONOTONIC through std::chrono::steady_clock; the head's clock on
// every target.
class SteadyClock final : public Clock {
 private:
  TimeNs DoNow() const override;
  void DoSleepUntil(TimeNs t) override;
};

// Milliseconds remaining until `deadline` (0 if passed), rounded up.
inline int RemainingMs(const Clock& clock, TimeNs deadline) {
  const TimeNs now = clock.Now();
  return now >= deadline ? 0 : static_cast<int>((deadline - now + kNsPerMs - 1) / kNsPerMs);
}

}  // namespace seamhead::hal
