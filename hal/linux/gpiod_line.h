// Digital lines on a Linux GPIO character device through libgpiod (v1 C
// API): GpioOut (camera trigger, projector pattern advance) and GpioIn
// (robot scan request, projector strobe) with edge events and debounce.
//
// A line is found by chip and then line: `chip` is a chip name
// ("gpiochip0"), a device path ("/dev/gpiochip0") or the chip's label
// ("9030000.pl061", "pinctrl-bcm2711"); the line by `offset`, or by `name`
// (gpio-line-names) when offset is -1. `active_low` is handed to the kernel
// (GPIOD_LINE_REQUEST_FLAG_ACTIVE_LOW): every level and edge here is logical.
//
// Open() requests the line (consumer "seamhead-<role>", visible in
// gpioinfo) and reports a wrong chip, a missing line or a line in use as one
// line naming role, chip and line. After Open(), SetState/Pulse/GetState/
// WaitEdge allocate nothing. Not thread safe.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "hal/clock.h"
#include "hal/digital_io.h"
#include "hal/linux/gpiod_lib.h"

namespace seamhead::linux_hal {

struct GpioLineConfig {
  std::string chip = "gpiochip0";  // name, /dev path or label
  int offset = -1;                 // line offset on the chip; -1: find by `name`
  std::string name;                // line name, used when offset is -1
  bool active_low = false;
};

// Shared by GpioOut and GpioIn: the chip and the requested line.
class GpioLineHandle {
 public:
  GpioLineHandle(const GpioLineConfig& config, const char* role, GpiodLib& lib);
  ~GpioLineHandle();
  GpioLineHandle(const GpioLineHandle&) = delete;
  GpioLineHandle& operator=(const GpioLineHandle&) = delete;

  // Finds chip and line; `output` requests it as output at `initial`, else
  // for both edges' events.
  Status Open(bool output, bool initial);
  void Close();
  bool is_open() const { return line_ != nullptr; }
  // "trigger (gpiochip0 line 5)" for messages.
  const char* describe() const { return describe_; }
  unsigned offset() const { return offset_; }
  GpiodLib& lib() { return lib_; }
  GpioLine* line() { return line_; }

 private:
  GpioLineConfig config_;
  std::string role_, consumer_;
  GpiodLib& lib_;
  GpioChip* chip_ = nullptr;
  GpioLine* line_ = nullptr;
  unsigned offset_ = 0;
  char describe_[128] = {};
};

class GpioOut final : public hal::DigitalOut {
 public:
  // `role` names the line in messages ("trigger", "pattern_advance").
  GpioOut(const GpioLineConfig& config, const char* role, GpiodLib& lib = SystemGpiodLib())
      : handle_(config, role, lib) {}
  // Requests the line as output, driven to `initial_active` (logical).
  Status Open(bool initial_active = false) { return handle_.Open(true, initial_active); }
  void Close() { handle_.Close(); }
  // The line's logical level as the kernel reads it back. Does not block.
  Result<bool> GetState();
  const char* describe() const { return handle_.describe(); }

 private:
  Status DoSetState(bool active) override;
  GpioLineHandle handle_;
};

// Edges closer than `debounce_us` after the last accepted edge are dropped
// (counted in bounces()); the first edge after Open() is always accepted.
// Timestamps are the kernel's (CLOCK_MONOTONIC, the hal::SteadyClock base).
// The kernel queues edges while nobody waits: WaitEdge() returns the oldest.
class GpioIn final : public hal::DigitalIn {
 public:
  GpioIn(const GpioLineConfig& config, std::uint32_t debounce_us, const char* role, hal::Clock& clock,
         GpiodLib& lib = SystemGpiodLib())
      : handle_(config, role, lib), debounce_ns_(debounce_us * hal::kNsPerUs), clock_(clock) {}
  // Requests the line for both edges' events.
  Status Open() {
    have_last_ = false;
    return handle_.Open(false, false);
  }
  void Close() { handle_.Close(); }
  std::uint32_t bounces() const { return bounces_; }
  const char* describe() const { return handle_.describe(); }

 private:
  Result<bool> DoGetState() override;
  Result<hal::Edge> DoWaitEdge(hal::TimeNs deadline) override;
  GpioLineHandle handle_;
  hal::TimeNs debounce_ns_;
  hal::Clock& clock_;
  bool have_last_ = false;
  hal::TimeNs last_edge_ns_ = 0;
  std::uint32_t bounces_ = 0;
};

// What `seamhead-head --probe` lists (start-up / technician tool; allocates;
// requests no line). ProbeGpioChips: every gpiochip0..63 that opens.
// ProbeGpioLine: where a configured line resolves, its name and its current
// user, or `error` (one line, as Open() would say it) when it does not.
struct ProbedGpioChip {
  std::string name, label;
  int lines = 0;
};
std::vector<ProbedGpioChip> ProbeGpioChips(GpiodLib& lib = SystemGpiodLib());

struct ProbedGpioLine {
  bool found = false;
  std::string chip, label;  // the chip's name and label
  unsigned offset = 0;
  std::string name, consumer;  // empty: unnamed / free
  std::string error;
};
ProbedGpioLine ProbeGpioLine(const GpioLineConfig& config, GpiodLib& lib = SystemGpiodLib());

}  // namespace seamhead::linux_hal
