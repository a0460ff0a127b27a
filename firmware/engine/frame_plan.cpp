#include "firmware/engine/frame_plan.h"

namespace seamhead::fw {

int FramePlan::patterns() const {
  int n = 0;
  for (int i = 0; i < count; ++i) n += frames[i].what == hal::Illumination::kPattern;
  return n;
}

int FramePlan::Find(hal::Illumination what) const {
  for (int i = 0; i < count; ++i)
    if (frames[i].what == what) return i;
  return -1;
}

FramePlan MakeFramePlan(int pattern_frames, bool uniform, bool dark) {
  FramePlan p;
  for (int i = 0; i < pattern_frames && p.count < limits::kMaxFramesPerScan; ++i)
    p.frames[p.count++] = {hal::Illumination::kPattern, i};
  if (uniform && p.count < limits::kMaxFramesPerScan) p.frames[p.count++] = {hal::Illumination::kUniform, 0};
  if (dark && p.count < limits::kMaxFramesPerScan) p.frames[p.count++] = {hal::Illumination::kDark, 0};
  return p;
}

}  // namespace seamhead::fw
