// Digital lines by capability: an output (camera trigger, projector pattern
// advance) and an input (the robot's scan request). Public methods are
// non-virtual and check arguments; backends implement the private Do* hooks.
// Levels are logical: active means asserted, whatever the wiring polarity.
#pragma once

#include <cstdint>

#include "algo/core/status.h"
#include "hal/clock.h"

namespace seamhead::hal {

class DigitalOut {
 public:
  static constexpr std::uint32_t kMaxPulseUs = 1000 * 1000;

  virtual ~DigitalOut() = default;
  // Drives the line active (true) or inactive (false). Does not block.
  Status SetState(bool active) { return DoSetState(active); }
  // A trigger pulse: active for at least width_us (1 .. kMaxPulseUs) on
  // `clock`, then inactive. Blocks for the width.
  Status Pulse(Clock& clock, std::uint32_t width_us) {
    if (width_us < 1 || width_us > kMaxPulseUs)
      return Status::Error(Code::kOutOfRange, "pulse width %u us outside 1..%u", width_us, kMaxPulseUs);
    SH_TRY(SetState(true));
    clock.SleepFor(width_us * kNsPerUs);
    return SetState(false);
  }

 private:
  virtual Status DoSetState(bool active) = 0;
};

struct Edge {
  bool rising = true;
  TimeNs timestamp_ns = 0;  // when the line changed, monotonic clock
};

class DigitalIn {
 public:
  virtual ~DigitalIn() = default;
  // Current logical level of the line. Does not block.
  Result<bool> GetState() { return DoGetState(); }
  // Blocks until the next (debounced) edge or `deadline` (kDeadlineExceeded).
  Result<Edge> WaitEdge(TimeNs deadline) { return DoWaitEdge(deadline); }

 private:
  virtual Result<bool> DoGetState() = 0;
  virtual Result<Edge> DoWaitEdge(TimeNs deadline) = 0;
};

}  // namespace seamhead::hal
