#include "algo/patterns.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <memory>
#include <numbers>

namespace seamhead {
namespace {

constexpr double kMinPeriodPx = 4;      // finest period of any sequence, projector px
constexpr double kMaxPeriodRatio = 16;  // period_ratio within (1, 16]
constexpr double kRandomLowPercentile = 0.01, kRandomHighPercentile = 0.99;

// SplitMix64 (Steele, Lea, Flood 2014): a small, portable generator, so a
// seed gives the same random stripes on every platform and compiler.
std::uint64_t SplitMix64(std::uint64_t* state) {
  std::uint64_t z = (*state += 0x9E3779B97F4A7C15ull);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

// Frame `frame` of random stripes over `width` columns: white noise (uniform;
// column x always gets the same sample, whatever the width), a Gaussian low
// pass of sigma = min_period / 2 (amplitude response exp(-pi^2 / 2) < 1 % at
// the cutoff), stretched to 0..255 between the 1st and 99th percentile.
void RenderRandomRow(const PatternConfig& c, int frame, std::uint8_t* row, int width) {
  const double sigma = c.min_period_px / 2;
  const int radius = static_cast<int>(std::ceil(4 * sigma));
  const int n = width + 2 * radius;
  std::unique_ptr<double[]> noise = std::make_unique<double[]>(n);
  std::unique_ptr<double[]> kernel = std::make_unique<double[]>(2 * radius + 1);
  std::unique_ptr<double[]> value = std::make_unique<double[]>(width);
  std::unique_ptr<double[]> sorted = std::make_unique<double[]>(width);
  std::uint64_t state = (static_cast<std::uint64_t>(c.seed) << 32) | static_cast<std::uint32_t>(frame);
  for (int i = 0; i < n; ++i) noise[i] = static_cast<double>(SplitMix64(&state) >> 11) * 0x1p-53 - 0.5;
  for (int k = -radius; k <= radius; ++k) kernel[k + radius] = std::exp(-0.5 * k * k / (sigma * sigma));
  for (int x = 0; x < width; ++x) {
    double s = 0;
    for (int k = 0; k <= 2 * radius; ++k) s += kernel[k] * noise[x + k];
    value[x] = sorted[x] = s;
  }
  const int lo_i = static_cast<int>(std::floor(kRandomLowPercentile * (width - 1)));
  const int hi_i = static_cast<int>(std::ceil(kRandomHighPercentile * (width - 1)));
  std::nth_element(sorted.get(), sorted.get() + lo_i, sorted.get() + width);
  const double lo = sorted[lo_i];
  std::nth_element(sorted.get(), sorted.get() + hi_i, sorted.get() + width);
  const double hi = sorted[hi_i];
  for (int x = 0; x < width; ++x) {
    const double t = hi > lo ? (value[x] - lo) / (hi - lo) : 0.5;
    row[x] = static_cast<std::uint8_t>(std::lround(std::clamp(t, 0.0, 1.0) * 255.0));
  }
}

}  // namespace

const char* PatternTypeName(PatternType type) {
  switch (type) {
    case PatternType::kSawtooth:
      return "sawtooth";
    case PatternType::kSinusoid:
      return "sinusoid";
    case PatternType::kRandom:
      return "random";
  }
  return "?";
}

bool ParsePatternType(const char* name, PatternType* type) {
  for (PatternType t : {PatternType::kSawtooth, PatternType::kSinusoid, PatternType::kRandom})
    if (std::strcmp(name, PatternTypeName(t)) == 0) {
      *type = t;
      return true;
    }
  return false;
}

int PatternPeriodCount(const PatternConfig& c) {
  switch (c.type) {
    case PatternType::kSawtooth:
      return c.levels;
    case PatternType::kSinusoid:
      return c.num_periods > 0 ? c.num_periods : c.levels;
    case PatternType::kRandom:
      return 0;
  }
  return 0;
}

double PatternPeriod(const PatternConfig& c, int k) {
  if (c.type == PatternType::kSinusoid && c.num_periods > 0) return c.periods_px[k];
  return c.coarsest_period_px / std::pow(c.period_ratio, k);  // pow(2, k) is exact
}

int PatternFrameCount(const PatternConfig& c) {
  switch (c.type) {
    case PatternType::kSawtooth:
      return 2 * c.levels;
    case PatternType::kSinusoid:
      return PatternPeriodCount(c) * c.shifts;
    case PatternType::kRandom:
      return c.frames;
  }
  return 0;
}

Status ValidatePatterns(const PatternConfig& c) {
  if (c.type == PatternType::kRandom) {
    if (c.frames < 2 || c.frames > limits::kMaxPatternFrames)
      return Status::Error(Code::kOutOfRange, "patterns.frames = %d, must be 2..%d", c.frames,
                           limits::kMaxPatternFrames);
    if (!(c.min_period_px >= kMinPeriodPx && c.min_period_px <= 256))
      return Status::Error(Code::kOutOfRange, "patterns.min_period_px = %g, must be within 4..256",
                           c.min_period_px);
  } else {
    const bool explicit_periods = c.type == PatternType::kSinusoid && c.num_periods > 0;
    if (!explicit_periods) {
      if (c.levels < 1 || c.levels > limits::kMaxPatternLevels)
        return Status::Error(Code::kOutOfRange, "patterns.levels = %d, must be 1..%d", c.levels,
                             limits::kMaxPatternLevels);
      if (!(c.period_ratio > 1 && c.period_ratio <= kMaxPeriodRatio))
        return Status::Error(Code::kOutOfRange, "patterns.period_ratio = %g, must be > 1 and <= %g",
                             c.period_ratio, kMaxPeriodRatio);
      const double finest = PatternPeriod(c, c.levels - 1);
      if (!(finest >= kMinPeriodPx))
        return Status::Error(Code::kOutOfRange,
                             "patterns.coarsest_period_px = %g leaves a finest period of %g px (< 4)",
                             c.coarsest_period_px, finest);
    } else {
      if (c.num_periods > limits::kMaxPatternLevels)
        return Status::Error(Code::kOutOfRange, "patterns.periods_px has %d periods, at most %d",
                             c.num_periods, limits::kMaxPatternLevels);
      for (int k = 0; k < c.num_periods; ++k)
        if (!(c.periods_px[k] >= kMinPeriodPx) || !std::isfinite(c.periods_px[k]))
          return Status::Error(Code::kOutOfRange, "patterns.periods_px[%d] = %g, must be >= 4 px", k,
                               c.periods_px[k]);
    }
    if (c.type == PatternType::kSawtooth) {
      for (int k = 0; k < c.levels; ++k)
        if (!(c.phase_offsets[k] >= 0 && c.phase_offsets[k] < 1))
          return Status::Error(Code::kOutOfRange, "patterns.phase_offsets[%d] = %g, must be within [0, 1)", k,
                               c.phase_offsets[k]);
    } else if (c.shifts < 3) {
      return Status::Error(Code::kOutOfRange, "patterns.shifts = %d, need 3 or more phase shifts per period",
                           c.shifts);
    } else if (!(c.amplitude_dn >= 1 && c.amplitude_dn <= 127.5)) {
      return Status::Error(Code::kOutOfRange, "patterns.amplitude_dn = %g, must be within 1..127.5",
                           c.amplitude_dn);
    }
  }
  if (PatternFrameCount(c) > limits::kMaxPatternFrames)  // only sinusoids can: periods x shifts
    return Status::Error(Code::kOutOfRange, "patterns.shifts = %d x %d periods gives %d frames, more than %d",
                         c.shifts, PatternPeriodCount(c), PatternFrameCount(c), limits::kMaxPatternFrames);
  if (!(c.image_px_per_projector_px > 0) || !std::isfinite(c.image_px_per_projector_px))
    return Status::Error(Code::kOutOfRange, "patterns.image_px_per_projector_px = %g, must be positive",
                         c.image_px_per_projector_px);
  return Status::Ok();
}

std::array<double, limits::kMaxPatternLevels> StaggeredPhaseOffsets(int levels, double period_ratio) {
  std::array<double, limits::kMaxPatternLevels> o{};
  levels = std::clamp(levels, 0, limits::kMaxPatternLevels);
  for (int k = 1; k < levels; ++k) {
    // Where the coarser levels wrap, in fractions of period k: level j wraps
    // at (n - o_j) P_j = (n - o_j) r^(k-j) P_k.
    std::array<double, limits::kMaxPatternLevels> at{};
    for (int j = 0; j < k; ++j) {  // insertion sort: at most 9 entries
      const double p = -o[j] * std::pow(period_ratio, k - j);
      const double a = p - std::floor(p);
      int i = j;
      for (; i > 0 && at[i - 1] > a; --i) at[i] = at[i - 1];
      at[i] = a;
    }
    double best_gap = at[0] + 1 - at[k - 1], mid = at[k - 1] + best_gap / 2;  // the gap across 1 -> 0
    for (int j = 1; j < k; ++j)
      if (at[j] - at[j - 1] > best_gap) {
        best_gap = at[j] - at[j - 1];
        mid = at[j - 1] + best_gap / 2;
      }
    // Level k wraps at fraction -o_k (mod 1).
    const double ok = -mid - std::floor(-mid);
    o[k] = ok >= 1 ? 0 : ok;
  }
  return o;
}

Status RenderPatternFrame(const PatternConfig& c, int index, MutableGray8 out) {
  SH_TRY(ValidatePatterns(c));
  if (index < 0 || index >= PatternFrameCount(c))
    return Status::Error(Code::kOutOfRange, "pattern index %d, sequence has %d frames", index,
                         PatternFrameCount(c));
  if (out.width < 1 || out.height < 1) return Status::Ok();
  std::uint8_t* row0 = out.row(0);
  switch (c.type) {
    case PatternType::kSawtooth: {
      const int level = index / 2;
      const bool inverse = (index % 2) == 1;
      const double period = PatternPeriod(c, level);
      const double offset = c.phase_offsets[level];
      for (int x = 0; x < out.width; ++x) {
        const double phase = std::fmod((x + 0.5) / period + offset, 1.0);
        const int v = static_cast<int>(std::lround(phase * 255.0));
        row0[x] = static_cast<std::uint8_t>(inverse ? 255 - v : v);
      }
      break;
    }
    case PatternType::kSinusoid: {
      const double period = PatternPeriod(c, index / c.shifts);
      const double shift = static_cast<double>(index % c.shifts) / c.shifts;
      for (int x = 0; x < out.width; ++x) {
        const double v =
            127.5 + c.amplitude_dn * std::cos(2 * std::numbers::pi * ((x + 0.5) / period - shift));
        row0[x] = static_cast<std::uint8_t>(std::lround(v));
      }
      break;
    }
    case PatternType::kRandom:
      RenderRandomRow(c, index, row0, out.width);
      break;
  }
  for (int y = 1; y < out.height; ++y) std::memcpy(out.row(y), row0, out.width);
  return Status::Ok();
}

Result<double> PatternRepeatDistance(const PatternConfig& c, int projector_width, double min_similarity,
                                     int max_shift_px, int window_radius_px) {
  SH_TRY(ValidatePatterns(c));
  if (projector_width < 1 || projector_width > limits::kMaxProjectorWidth)
    return Status::Error(Code::kOutOfRange, "projector width %d px, must be 1..%d", projector_width,
                         limits::kMaxProjectorWidth);
  if (window_radius_px < 0 || 2 * window_radius_px >= projector_width)
    return Status::Error(Code::kOutOfRange, "window radius %d px for a projector %d px wide",
                         window_radius_px, projector_width);
  const int w = projector_width, f = PatternFrameCount(c), h = window_radius_px;
  // Each column's code over the frames, zero mean; energy_sum[x] is the sum
  // of the codes' energies of columns 0 .. x-1.
  std::unique_ptr<float[]> code = std::make_unique<float[]>(static_cast<std::size_t>(w) * f);
  std::unique_ptr<double[]> energy_sum = std::make_unique<double[]>(w + 1);
  std::unique_ptr<double[]> dot_sum = std::make_unique<double[]>(w + 1);
  Image<std::uint8_t> row;
  row.Allocate(w, 1);
  for (int i = 0; i < f; ++i) {
    SH_TRY(RenderPatternFrame(c, i, row.view()));
    for (int x = 0; x < w; ++x) code[static_cast<std::size_t>(x) * f + i] = row.view().at(x, 0);
  }
  energy_sum[0] = 0;
  for (int x = 0; x < w; ++x) {
    float* v = &code[static_cast<std::size_t>(x) * f];
    double mean = 0, energy = 0;
    for (int i = 0; i < f; ++i) mean += v[i];
    mean /= f;
    for (int i = 0; i < f; ++i) {
      v[i] = static_cast<float>(v[i] - mean);
      energy += static_cast<double>(v[i]) * v[i];
    }
    energy_sum[x + 1] = energy_sum[x] + energy;
  }
  // For every shift s, every window pair (x-h .. x+h, x+s-h .. x+s+h). A
  // column's main peak ends toward larger columns (right_out) or smaller ones
  // (left_out) at the first shift whose similarity falls below
  // kPatternPeakEndSimilarity; a similarity of min_similarity or more after
  // that is a repeat.
  std::unique_ptr<bool[]> right_out = std::make_unique<bool[]>(w);
  std::unique_ptr<bool[]> left_out = std::make_unique<bool[]>(w);
  const int max_shift = max_shift_px > 0 ? std::min(max_shift_px, w - 1) : w - 1;
  const double peak_end = std::min(min_similarity, kPatternPeakEndSimilarity);
  for (int s = 1; s <= max_shift; ++s) {
    dot_sum[0] = 0;
    for (int x = 0; x + s < w; ++x) {
      const float* a = &code[static_cast<std::size_t>(x) * f];
      const float* b = &code[static_cast<std::size_t>(x + s) * f];
      float dot = 0;
      for (int i = 0; i < f; ++i) dot += a[i] * b[i];
      dot_sum[x + 1] = dot_sum[x] + dot;
    }
    for (int x = h; x + s + h < w; ++x) {
      const double dot = dot_sum[x + h + 1] - dot_sum[x - h];
      const double energy =
          energy_sum[x + h + 1] - energy_sum[x - h] + energy_sum[x + s + h + 1] - energy_sum[x + s - h];
      if (!(energy > 1e-6)) continue;  // constant codes: nothing to match, nothing repeats
      const double similarity = 2 * dot / energy;
      if (similarity < peak_end) {
        right_out[x] = left_out[x + s] = true;
      } else if (similarity >= min_similarity && s >= kMinPatternRepeatShiftPx &&
                 (right_out[x] || left_out[x + s])) {
        return static_cast<double>(s);
      }
    }
  }
  return std::numeric_limits<double>::infinity();
}

Status CheckPatternAlias(const PatternConfig& c, int projector_width, int num_disparities,
                         int window_radius_px, double near_mm, double far_mm) {
  SH_TRY(ValidatePatterns(c));
  const int width = projector_width > 0 ? projector_width : limits::kMaxProjectorWidth;
  const double k = c.image_px_per_projector_px;
  // A repeat of s projector px is a repeat of s * k image px; only those
  // within the search (s * k <= num_disparities) can alias. The matcher's
  // window (2r+1 image px along the row) spans about 2r/k + 1 projector
  // columns; rounded down, so the check errs on the strict side.
  const int max_shift = static_cast<int>(std::floor(num_disparities / k));
  if (max_shift < kMinPatternRepeatShiftPx) return Status::Ok();
  const int h = std::min(static_cast<int>(std::floor(std::max(window_radius_px, 0) / k)), (width - 1) / 2);
  SH_ASSIGN_OR_RETURN(const double repeat,
                      PatternRepeatDistance(c, width, kPatternRepeatSimilarity, max_shift, h));
  if (!(repeat * k <= num_disparities)) return Status::Ok();
  const char* key = c.type == PatternType::kRandom                          ? "patterns.seed"
                    : c.type == PatternType::kSinusoid && c.num_periods > 0 ? "patterns.periods_px"
                                                                            : "patterns.coarsest_period_px";
  return Status::Error(Code::kOutOfRange,
                       "working range [%g, %g] mm needs %d disparities, the patterns repeat after %.0f px "
                       "(%g projector px x %g): change %s or the range",
                       near_mm, far_mm, num_disparities, repeat * k, repeat, k, key);
}

}  // namespace seamhead
