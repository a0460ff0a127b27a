// Digital lines by capability: an output (camera / projector trigger) and an
// input (scan request, projector ready). Public methods are non-virtual and
// check state; backends implement the private Do* hooks.
#pragma once

#include "algo/core/status.h"

namespace seamhead::hal {

class DigitalOut {
 public:
  virtual ~DigitalOut() = default;
  // Drives the line active (true) or inactive (false). Does not block.
  Status SetState(bool active) { return DoSetState(active); }
  // A trigger pulse: active, then inactive.
  Status Pulse() {
    SH_TRY(SetState(true));
    return SetState(false);
  }

 private:
  virtual Status DoSetState(bool active) = 0;
};

class DigitalIn {
 public:
  virtual ~DigitalIn() = default;
  // Current logical level of the line. Does not block.
  Result<bool> GetState() { return DoGetState(); }

 private:
  virtual Result<bool> DoGetState() = 0;
};

}  // namespace seamhead::hal
