#include "hal/linux/gpio_projector.h"

namespace seamhead::linux_hal {

GpioProjector::GpioProjector(const GpioProjectorConfig& config, hal::DigitalOut& advance,
                             hal::DigitalIn& strobe, hal::Clock& clock)
    : config_(config), advance_(advance), strobe_(strobe), clock_(clock) {}

Status GpioProjector::DoLoadPatterns(std::span<const Gray8> patterns) {
  const int n = static_cast<int>(patterns.size());
  if (config_.advance_pulse_us < 1 || config_.advance_pulse_us > hal::DigitalOut::kMaxPulseUs)
    return Status::Error(Code::kOutOfRange, "projector: advance pulse %u us outside 1..%u",
                         config_.advance_pulse_us, hal::DigitalOut::kMaxPulseUs);
  const int slots = config_.sequence.empty() ? n : static_cast<int>(config_.sequence.size());
  if (slots < 1 || slots > kMaxSlots)
    return Status::Error(Code::kOutOfRange, "projector: stored sequence of %d slots (1..%d)", slots,
                         kMaxSlots);
  for (int i = 0; i < slots; ++i) {
    const ProjectorSlot s =
        config_.sequence.empty() ? ProjectorSlot{hal::Illumination::kPattern, i} : config_.sequence[i];
    if (s.what == hal::Illumination::kPattern && (s.index < 0 || s.index >= n))
      return Status::Error(Code::kOutOfRange,
                           "projector: stored slot %d is pattern %d, but %d patterns are loaded", i, s.index,
                           n);
    table_[i] = s;
  }
  slots_ = slots;
  loaded_ = n;
  position_ = -1;
  awaiting_ready_ = false;
  return Status::Ok();
}

bool GpioProjector::Matches(int slot, hal::Illumination what, int index) const {
  const ProjectorSlot& s = table_[slot];
  return s.what == what && (what != hal::Illumination::kPattern || s.index == index);
}

Status GpioProjector::DoSelect(hal::Illumination what, int index) {
  if (slots_ == 0) return Status::Error(Code::kFailedPrecondition, "projector: no patterns loaded");
  if (what == hal::Illumination::kPattern && (index < 0 || index >= loaded_))
    return Status::Error(Code::kOutOfRange, "projector: pattern %d of %d", index, loaded_);
  const int next = (position_ + 1) % slots_;
  if (Matches(next, what, index)) {
    advanced_at_ = clock_.Now();
    SH_TRY(advance_.Pulse(clock_, config_.advance_pulse_us).WithContext("projector advance: "));
    position_ = next;
    awaiting_ready_ = true;
    return Status::Ok();
  }
  if (position_ >= 0 && Matches(position_, what, index)) return Status::Ok();  // already on screen
  const ProjectorSlot& s = table_[next];
  return Status::Error(
      Code::kFailedPrecondition,
      "projector: %s %d selected, but the DLP's stored sequence shows %s %d next (slot %d of %d); "
      "it only steps forward",
      hal::IlluminationName(what), index, hal::IlluminationName(s.what), s.index, next, slots_);
}

Status GpioProjector::DoWaitReady(hal::TimeNs deadline) {
  if (!awaiting_ready_) return Status::Ok();
  const hal::TimeNs start = clock_.Now();
  for (;;) {
    Result<hal::Edge> edge = strobe_.WaitEdge(deadline);
    if (!edge.ok()) {
      if (edge.status().code() != Code::kDeadlineExceeded) return edge.status();
      return Status::Error(
          Code::kDeadlineExceeded, "no strobe edge within %d ms after advancing to slot %d",
          static_cast<int>(((deadline > start ? deadline - start : 0) + hal::kNsPerMs / 2) / hal::kNsPerMs),
          position_);
    }
    if (edge->timestamp_ns < advanced_at_ || edge->rising != config_.strobe_rising) continue;  // earlier slot
    awaiting_ready_ = false;
    return Status::Ok();
  }
}

}  // namespace seamhead::linux_hal
