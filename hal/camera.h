// A hardware-triggered stereo camera pair. Both sensors expose on the same
// trigger edge; each delivered pair carries the driver's sequence number and
// the exposure timestamp.
#pragma once

#include <cstdint>

#include "algo/core/image.h"
#include "algo/core/status.h"

namespace seamhead::hal {

struct FrameInfo {
  std::uint32_t sequence = 0;      // increments by one per trigger; gaps mean lost frames
  std::uint64_t timestamp_ns = 0;  // start of exposure, monotonic clock, ns
};

class StereoCamera {
 public:
  virtual ~StereoCamera() = default;
  int width() const { return DoWidth(); }
  int height() const { return DoHeight(); }

  // Arms the sensors for external trigger / disarms them.
  Status Start() { return DoStart(); }
  Status Stop() { return DoStop(); }

  // Blocks up to timeout_ms for the next triggered pair and copies it into
  // left/right (each width() x height()). kDeadlineExceeded if none came,
  // kDataLoss if the frame arrived damaged. Allocates nothing.
  Result<FrameInfo> Retrieve(MutableGray8 left, MutableGray8 right, int timeout_ms) {
    if (left.width != width() || left.height != height() || right.width != width() ||
        right.height != height())
      return Status::Error(Code::kInvalidArgument, "camera: buffers are not %dx%d", width(), height());
    return DoRetrieve(left, right, timeout_ms);
  }

 private:
  virtual int DoWidth() const = 0;
  virtual int DoHeight() const = 0;
  virtual Status DoStart() = 0;
  virtual Status DoStop() = 0;
  virtual Result<FrameInfo> DoRetrieve(MutableGray8 left, MutableGray8 right, int timeout_ms) = 0;
};

}  // namespace seamhead::hal
