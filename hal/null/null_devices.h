// The null backend: devices that are not there. A camera that never
// delivers (kUnavailable), a projector without pattern memory, lines that
// do nothing. For heads without a projector or trigger wiring, for
// composition roots that lack a device, and for tests of the layers above.
#pragma once

#include "hal/camera.h"
#include "hal/digital_io.h"
#include "hal/projector.h"

namespace seamhead::hal {

class NullCamera final : public StereoCamera {
 public:
  NullCamera(int width, int height) : width_(width), height_(height) {}

 private:
  int DoWidth() const override { return width_; }
  int DoHeight() const override { return height_; }
  Status DoStart() override {
    started_ = true;
    return Status::Ok();
  }
  Status DoStop() override {
    started_ = false;
    return Status::Ok();
  }
  bool DoStarted() const override { return started_; }
  Result<StereoFrame> DoAcquire(TimeNs) override {
    return Status::Error(Code::kUnavailable, "null camera: no camera is configured");
  }
  Status DoRelease(const StereoFrame&) override {
    return Status::Error(Code::kInvalidArgument, "null camera: it lent no frame");
  }
  int DoFlush() override { return 0; }
  CameraCounters DoCounters() const override { return {}; }
  int width_, height_;
  bool started_ = false;
};

// Shows nothing; holds no patterns (capacity 0); always ready.
class NullProjector final : public Projector {
 private:
  int DoWidth() const override { return 0; }
  int DoHeight() const override { return 0; }
  int DoCapacity() const override { return 0; }
  Status DoLoadPatterns(std::span<const Gray8>) override { return Status::Ok(); }
  Status DoSelect(Illumination, int) override { return Status::Ok(); }
  Status DoWaitReady(TimeNs) override { return Status::Ok(); }
};

class NullDigitalOut final : public DigitalOut {
 private:
  Status DoSetState(bool) override { return Status::Ok(); }
};

// A line that stays inactive: no edge ever comes.
class NullDigitalIn final : public DigitalIn {
 public:
  explicit NullDigitalIn(Clock& clock) : clock_(clock) {}

 private:
  Result<bool> DoGetState() override { return false; }
  Result<Edge> DoWaitEdge(TimeNs deadline) override {
    clock_.SleepUntil(deadline);
    return Status::Error(Code::kDeadlineExceeded, "null input: no edge (no line is configured)");
  }
  Clock& clock_;
};

}  // namespace seamhead::hal
