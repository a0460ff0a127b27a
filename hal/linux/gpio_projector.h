// A DLP projector whose pattern sequence is stored in its own flash (a
// LightCrafter-class controller in "pattern sequence, trigger in" mode),
// driven by two wires: a pattern-advance output (each pulse shows the next
// stored slot) and the projector's strobe / trigger-out input (an edge when
// the slot is on screen).
//
// LoadPatterns() sends nothing: the images must already be in the DLP's
// flash, in the order of `sequence`. It only checks the count against
// `capacity` (and the image size against width x height, in hal::Projector)
// and arms the sequence at its start.
//
// `sequence` lists the stored slots in order: patterns by index, and the
// uniform (white) and dark slots if the flash holds them. Empty: the loaded
// patterns 0..n-1. Select() must follow the stored order: selecting the next
// slot pulses the advance line once (`advance_pulse_us`, blocking for that
// width); selecting the slot already shown pulses nothing; anything else is
// kFailedPrecondition, since the DLP can only step forward (it wraps from
// the last slot to the first). WaitReady() then waits for the strobe edge
// (`strobe_rising`) stamped after the advance pulse; edges from earlier
// slots are skipped.
#pragma once

#include <cstdint>
#include <vector>

#include "hal/clock.h"
#include "hal/digital_io.h"
#include "hal/projector.h"

namespace seamhead::linux_hal {

struct ProjectorSlot {
  hal::Illumination what = hal::Illumination::kPattern;
  int index = 0;  // pattern index for kPattern
};

struct GpioProjectorConfig {
  int width = 912, height = 1140;       // the DLP's native resolution (LightCrafter 4500)
  int capacity = 64;                    // patterns the flash sequence holds
  std::vector<ProjectorSlot> sequence;  // stored slot order; empty = patterns 0..n-1
  std::uint32_t advance_pulse_us = 100;
  bool strobe_rising = true;  // which strobe edge means "on screen"
};

class GpioProjector final : public hal::Projector {
 public:
  static constexpr int kMaxSlots = 256;

  // `advance` and `strobe` are opened lines (e.g. GpioOut / GpioIn); all
  // three references must outlive the projector.
  GpioProjector(const GpioProjectorConfig& config, hal::DigitalOut& advance, hal::DigitalIn& strobe,
                hal::Clock& clock);

  // Slot shown now (-1 before the first advance).
  int position() const { return position_; }
  int slots() const { return slots_; }

 private:
  int DoWidth() const override { return config_.width; }
  int DoHeight() const override { return config_.height; }
  int DoCapacity() const override { return config_.capacity; }
  Status DoLoadPatterns(std::span<const Gray8> patterns) override;
  Status DoSelect(hal::Illumination what, int index) override;
  Status DoWaitReady(hal::TimeNs deadline) override;
  bool Matches(int slot, hal::Illumination what, int index) const;

  GpioProjectorConfig config_;
  hal::DigitalOut& advance_;
  hal::DigitalIn& strobe_;
  hal::Clock& clock_;
  ProjectorSlot table_[kMaxSlots];
  int slots_ = 0;
  int loaded_ = 0;
  int position_ = -1;
  bool awaiting_ready_ = false;
  hal::TimeNs advanced_at_ = 0;
};

}  // namespace seamhead::linux_hal
