#include "algo/patterns.h"

#include <cmath>

#include "config/limits.h"

namespace seamhead {

Status ValidateSawtooth(const SawtoothConfig& c) {
  if (c.levels < 1 || c.levels > limits::kMaxPatternLevels)
    return Status::Error(Code::kOutOfRange, "patterns.levels = %d, must be 1..%d", c.levels,
                         limits::kMaxPatternLevels);
  if (2 * c.levels > limits::kMaxPatternFrames)
    return Status::Error(Code::kOutOfRange, "patterns.levels = %d gives more than %d frames", c.levels,
                         limits::kMaxPatternFrames);
  const double finest = c.coarsest_period_px / std::ldexp(1.0, c.levels - 1);
  if (!(finest >= 4.0))
    return Status::Error(Code::kOutOfRange,
                         "patterns.coarsest_period_px = %g leaves a finest period of %g px (< 4)",
                         c.coarsest_period_px, finest);
  return Status::Ok();
}

Status RenderSawtoothFrame(const SawtoothConfig& c, int index, MutableGray8 out) {
  SH_TRY(ValidateSawtooth(c));
  if (index < 0 || index >= SawtoothFrameCount(c))
    return Status::Error(Code::kOutOfRange, "pattern index %d, sequence has %d frames", index,
                         SawtoothFrameCount(c));
  const int level = index / 2;
  const bool inverse = (index % 2) == 1;
  const double period = c.coarsest_period_px / std::ldexp(1.0, level);
  std::uint8_t* row0 = out.row(0);
  for (int x = 0; x < out.width; ++x) {
    const double phase = std::fmod((x + 0.5) / period, 1.0);
    const int v = static_cast<int>(std::lround(phase * 255.0));
    row0[x] = static_cast<std::uint8_t>(inverse ? 255 - v : v);
  }
  for (int y = 1; y < out.height; ++y) {
    std::uint8_t* r = out.row(y);
    for (int x = 0; x < out.width; ++x) r[x] = row0[x];
  }
  return Status::Ok();
}

}  // namespace seamhead
