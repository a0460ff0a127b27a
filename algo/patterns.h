// Multi-level dual saw-tooth gray stripe sequence.
//
// Level k (k = 0 .. levels-1) has period P_k = coarsest_period / 2^k
// projector pixels. It contributes two frames: a linear ramp 0..255 over each
// period and its inverse (255 - ramp). Stripes run along the projector's
// rows direction (values change with projector column only), i.e. across a
// horizontal epipolar direction. Frame order: L0 ramp, L0 inverse, L1 ramp, ...
#pragma once

#include <cstdint>

#include "algo/core/image.h"
#include "algo/core/status.h"

namespace seamhead {

struct SawtoothConfig {
  int levels = 4;                   // number of levels, 1 .. limits::kMaxPatternLevels
  double coarsest_period_px = 128;  // period of level 0, projector px; the finest must stay >= 4
};

inline int SawtoothFrameCount(const SawtoothConfig& c) {
  return 2 * c.levels;
}

Status ValidateSawtooth(const SawtoothConfig& c);

// Writes frame `index` (0 .. 2*levels-1) into `out` (projector-sized).
Status RenderSawtoothFrame(const SawtoothConfig& c, int index, MutableGray8 out);

}  // namespace seamhead
