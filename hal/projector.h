// The pattern projector. Patterns are uploaded once at configure time (as to
// a DLP controller's pattern memory); a scan then selects what the next
// camera trigger shows and waits for the projector's "pattern ready" (on a
// DLP: its strobe / trigger-out line) before the cameras are triggered.
// Images are 8-bit, projector-sized.
#pragma once

#include <span>

#include "algo/core/image.h"
#include "algo/core/status.h"
#include "hal/clock.h"

namespace seamhead::hal {

enum class Illumination { kPattern, kUniform, kDark };

class Projector {
 public:
  virtual ~Projector() = default;
  int width() const { return DoWidth(); }
  int height() const { return DoHeight(); }
  // How many patterns the projector's memory holds.
  int capacity() const { return DoCapacity(); }

  // Configure time: stores the sequence; may allocate. Each image must be
  // width() x height().
  Status LoadPatterns(std::span<const Gray8> patterns) {
    if (static_cast<int>(patterns.size()) > capacity())
      return Status::Error(Code::kResourceExhausted, "projector: %zu patterns, its memory holds %d",
                           patterns.size(), capacity());
    for (std::size_t i = 0; i < patterns.size(); ++i)
      if (patterns[i].width != width() || patterns[i].height != height())
        return Status::Error(Code::kInvalidArgument, "pattern %zu is %dx%d, projector is %dx%d", i,
                             patterns[i].width, patterns[i].height, width(), height());
    return DoLoadPatterns(patterns);
  }
  // Chooses what is shown from now on: pattern `index`, a uniform full-white
  // field, or nothing (dark). On a DLP this is the pattern-advance pulse.
  // Does not block.
  Status Select(Illumination what, int index = 0) { return DoSelect(what, index); }
  // Blocks until the selection is on screen (the projector's ready / strobe
  // handshake) or `deadline` passes (kDeadlineExceeded).
  Status WaitReady(TimeNs deadline) { return DoWaitReady(deadline); }

 private:
  virtual int DoWidth() const = 0;
  virtual int DoHeight() const = 0;
  virtual int DoCapacity() const = 0;
  virtual Status DoLoadPatterns(std::span<const Gray8> patterns) = 0;
  virtual Status DoSelect(Illumination what, int index) = 0;
  virtual Status DoWaitReady(TimeNs deadline) = 0;
};

const char* IlluminationName(Illumination what);

}  // namespace seamhead::hal
