// The frames of one scan, in capture order: what the projector shows for
// each trigger.
#pragma once

#include <array>

#include "config/limits.h"
#include "hal/projector.h"

namespace seamhead::fw {

struct FrameRole {
  hal::Illumination what = hal::Illumination::kPattern;
  int index = 0;  // pattern index for kPattern
};

struct FramePlan {
  std::array<FrameRole, limits::kMaxFramesPerScan> frames{};
  int count = 0;
  int patterns() const;
  int Find(hal::Illumination what) const;  // first frame with that role, or -1
};

// Patterns first (in sequence order), then uniform, then dark.
FramePlan MakeFramePlan(int pattern_frames, bool uniform, bool dark);

}  // namespace seamhead::fw
