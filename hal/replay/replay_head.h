// A recorded sensor head: serves the frames of a saved capture, one pair per
// trigger, in capture order. The projector checks that what the firmware
// selects matches the role the frame was recorded with.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <span>

#include "algo/core/image.h"
#include "config/limits.h"
#include "hal/camera.h"
#include "hal/digital_io.h"
#include "hal/projector.h"

namespace seamhead::replay {

class ReplayHead;

class ReplayTrigger final : public hal::DigitalOut {
 public:
  explicit ReplayTrigger(ReplayHead& h) : head_(h) {}

 private:
  Status DoSetState(bool active) override;
  ReplayHead& head_;
  bool state_ = false;
};

// The patterns were projected when the capture was made: nothing to load
// (capacity 0); a selection is checked against the recorded role.
class ReplayProjector final : public hal::Projector {
 public:
  explicit ReplayProjector(ReplayHead& h) : head_(h) {}

 private:
  int DoWidth() const override { return 0; }
  int DoHeight() const override { return 0; }
  int DoCapacity() const override { return 0; }
  Status DoLoadPatterns(std::span<const Gray8>) override { return Status::Ok(); }
  Status DoSelect(hal::Illumination what, int index) override;
  Status DoWaitReady(hal::TimeNs) override { return Status::Ok(); }
  ReplayHead& head_;
};

// Lends the recorded frames themselves (no copy). The capture replays from
// its first frame on every Start() or Flush().
class ReplayCamera final : public hal::StereoCamera {
 public:
  explicit ReplayCamera(ReplayHead& h) : head_(h) {}

 private:
  int DoWidth() const override;
  int DoHeight() const override;
  Status DoStart() override;
  Status DoStop() override;
  bool DoStarted() const override;
  Result<hal::StereoFrame> DoAcquire(hal::TimeNs deadline) override;
  Status DoRelease(const hal::StereoFrame& frame) override;
  int DoFlush() override;
  hal::CameraCounters DoCounters() const override { return counters_; }
  ReplayHead& head_;
  hal::CameraCounters counters_;
};

class ReplayHead {
 public:
  ReplayHead() : trigger_(*this), projector_(*this), camera_(*this) {}
  // Allocates `roles.size()` frame pairs of width x height.
  Status Configure(int width, int height, std::span<const hal::Illumination> roles);
  // Storage of recorded frame `i`, camera 0 (left) or 1 (right), to fill.
  MutableGray8 frame(int i, int cam) { return frames_[2 * i + cam].view(); }
  int frames() const { return count_; }

  hal::DigitalOut& camera_trigger() { return trigger_; }
  hal::Projector& projector() { return projector_; }
  hal::StereoCamera& camera() { return camera_; }

 private:
  friend class ReplayTrigger;
  friend class ReplayProjector;
  friend class ReplayCamera;
  ReplayTrigger trigger_;
  ReplayProjector projector_;
  ReplayCamera camera_;
  int width_ = 0, height_ = 0, count_ = 0;
  std::array<hal::Illumination, limits::kMaxFramesPerScan> roles_{};
  std::unique_ptr<Image<std::uint8_t>[]> frames_;
  int next_ = 0;      // next frame to expose
  int exposed_ = -1;  // frame waiting to be acquired
  int lent_ = -1;     // frame lent to the engine
  bool started_ = false;
  hal::Illumination selected_ = hal::Illumination::kDark;
  Status pending_error_;
};

}  // namespace seamhead::replay
