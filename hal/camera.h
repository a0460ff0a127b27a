// A hardware-triggered stereo camera pair. Both sensors expose on the same
// trigger edge. Frames are lent, not copied: Acquire() hands out views of the
// backend's own buffers (V4L2 mmap style) and Release() gives them back; a
// backend holds a fixed number of buffers allocated at Configure/Start.
#pragma once

#include <cstdint>

#include "algo/core/image.h"
#include "algo/core/status.h"
#include "hal/clock.h"

namespace seamhead::hal {

struct FrameInfo {
  std::uint32_t sequence = 0;  // increments by one per trigger; gaps mean lost frames
  TimeNs timestamp_ns = 0;     // start of exposure, monotonic clock, ns
};

// A borrowed stereo pair. The views stay valid until the frame is released.
struct StereoFrame {
  Gray8 left, right;
  FrameInfo info;     // of the pair (the left sensor's sequence and timestamp)
  int buffer = -1;    // backend's buffer slot; -1 = no frame
  bool valid() const { return buffer >= 0; }
};

// Fault counters a controller can read (monotonic since start-up).
struct CameraCounters {
  std::uint32_t frames = 0;         // pairs delivered
  std::uint32_t dropped = 0;        // frames the driver lost or overwrote
  std::uint32_t timeouts = 0;       // Acquire deadlines that passed
  std::uint32_t out_of_order = 0;   // frames with a sequence going backwards / unpaired
  std::uint32_t restarts = 0;       // stream restarts after failures
  std::uint32_t reopens = 0;        // device reopened after repeated failures
};

class StereoCamera {
 public:
  virtual ~StereoCamera() = default;
  int width() const { return DoWidth(); }
  int height() const { return DoHeight(); }

  // Starts streaming / arms the sensors for external trigger. Called once
  // when the head starts, not per scan. Stop() ends it.
  Status Start() { return DoStart(); }
  Status Stop() { return DoStop(); }
  bool started() const { return DoStarted(); }

  // Blocks until the next triggered pair is in or `deadline` (hal::Clock
  // time) passes: kDeadlineExceeded then, kDataLoss for a damaged frame,
  // kFailedPrecondition when not started or when every buffer is lent.
  // Allocates nothing; the frame must be given back with Release().
  Result<StereoFrame> Acquire(TimeNs deadline) {
    if (!started()) return Status::Error(Code::kFailedPrecondition, "camera: not started");
    return DoAcquire(deadline);
  }
  // Gives a borrowed frame's buffers back to the camera's queue.
  Status Release(const StereoFrame& frame) {
    if (!frame.valid()) return Status::Error(Code::kInvalidArgument, "camera: release of no frame");
    return DoRelease(frame);
  }
  // Drops every pair already queued (left over from an aborted scan);
  // returns how many. Does not block.
  int Flush() { return DoFlush(); }

  CameraCounters counters() const { return DoCounters(); }

 private:
  virtual int DoWidth() const = 0;
  virtual int DoHeight() const = 0;
  virtual Status DoStart() = 0;
  virtual Status DoStop() = 0;
  virtual bool DoStarted() const = 0;
  virtual Result<StereoFrame> DoAcquire(TimeNs deadline) = 0;
  virtual Status DoRelease(const StereoFrame& frame) = 0;
  virtual int DoFlush() = 0;
  virtual CameraCounters DoCounters() const = 0;
};

}  // namespace seamhead::hal
