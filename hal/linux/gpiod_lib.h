// The libgpiod (v1 C API) boundary of the GPIO backend: the dozen calls it
// makes, behind an interface so that a fake can simulate lines, bounce and
// errors in unit tests. Each call behaves as its libgpiod function: nullptr
// or -1 with errno set on failure. Handles are opaque. Nothing here
// allocates except opening a chip (libgpiod's own, at start-up).
#pragma once

#include <cstdint>

#include "hal/clock.h"

namespace seamhead::linux_hal {

struct GpioChip;  // gpiod_chip
struct GpioLine;  // gpiod_line

enum class ChipBy { kName, kLabel, kPath };  // "gpiochip0", "9030000.pl061", "/dev/gpiochip0"

struct GpioEvent {
  bool rising = true;            // logical edge (active-low is applied by the kernel)
  hal::TimeNs timestamp_ns = 0;  // kernel's CLOCK_MONOTONIC event time
};

class GpiodLib {
 public:
  virtual ~GpiodLib() = default;
  virtual GpioChip* OpenChip(ChipBy by, const char* id) = 0;  // gpiod_chip_open_by_{name,label,path}
  virtual void CloseChip(GpioChip* chip) = 0;
  virtual const char* ChipName(GpioChip* chip) = 0;
  virtual const char* ChipLabel(GpioChip* chip) = 0;
  virtual int NumLines(GpioChip* chip) = 0;
  virtual GpioLine* GetLine(GpioChip* chip, unsigned offset) = 0;    // gpiod_chip_get_line
  virtual GpioLine* FindLine(GpioChip* chip, const char* name) = 0;  // gpiod_chip_find_line
  virtual unsigned LineOffset(GpioLine* line) = 0;
  virtual const char* LineName(GpioLine* line) = 0;      // nullptr when unnamed
  virtual const char* LineConsumer(GpioLine* line) = 0;  // nullptr when unused
  // gpiod_line_request_output_flags / _both_edges_events_flags.
  virtual int RequestOutput(GpioLine* line, const char* consumer, bool active_low, int initial) = 0;
  virtual int RequestBothEdges(GpioLine* line, const char* consumer, bool active_low) = 0;
  virtual void Release(GpioLine* line) = 0;
  virtual int SetValue(GpioLine* line, int value) = 0;  // logical
  virtual int GetValue(GpioLine* line) = 0;             // logical
  // gpiod_line_event_wait: 1 an event is ready, 0 timeout, -1 error.
  virtual int WaitEvent(GpioLine* line, hal::TimeNs timeout_ns) = 0;
  virtual int ReadEvent(GpioLine* line, GpioEvent* event) = 0;  // gpiod_line_event_read
};

// libgpiod itself.
GpiodLib& SystemGpiodLib();

}  // namespace seamhead::linux_hal
