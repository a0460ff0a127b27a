// Projector pattern sequences: what the projector casts, frame by frame.
//
// Every frame is a stripe image: values change with projector column only
// (stripes along the projector's rows direction, across the horizontal
// epipolar direction), every row is the same. The matcher (algo/sssd,
// normalized spacetime SSD) only compares the temporal codes of pixels — the
// vector of a pixel's values over the frames — so it works with any sequence
// whose columns have distinct codes. Three kinds (PatternType):
//
//   sawtooth  multi-level dual saw-tooth. Level k (k = 0 .. levels-1) has
//             period P_k = coarsest_period_px / period_ratio^k projector px
//             and gives two frames: a linear ramp 0..255 over each period and
//             its inverse (255 - ramp), shifted by phase_offsets[k] periods.
//             Frame order: L0 ramp, L0 inverse, L1 ramp, ...
//   sinusoid  phase-shifted sinusoids: for each period P_k, `shifts` frames
//             127.5 + A cos(2 pi (x / P_k - j / shifts)), j = 0 .. shifts-1,
//             A = amplitude_dn (default 125: full swing with a small margin).
//             Frame order: P0 shift 0, P0 shift 1, ..., P1 shift 0, ...
//   random    band-limited random stripes: per frame, white noise along the
//             columns, low-pass filtered (Gaussian, sigma = min_period_px / 2:
//             the amplitude response at the cutoff period is below 1 %) and
//             stretched to 0..255 between its 1st and 99th percentile.
//
// Rendering happens at configure / upload time and allocates (random
// patterns need a row of work space); nothing here runs on the scan path.
#pragma once

#include <array>
#include <cstdint>

#include "algo/core/image.h"
#include "algo/core/status.h"
#include "config/limits.h"

namespace seamhead {

enum class PatternType { kSawtooth, kSinusoid, kRandom };

// "sawtooth", "sinusoid", "random".
const char* PatternTypeName(PatternType type);
// Parses a name of PatternTypeName; false if it is none of them.
bool ParsePatternType(const char* name, PatternType* type);

struct PatternConfig {
  PatternType type = PatternType::kSawtooth;
  // Periods of the saw-tooth levels and (without periods_px) of the sinusoids:
  // P_k = coarsest_period_px / period_ratio^k, k = 0 .. levels-1; the finest must stay >= 4 px.
  int levels = 4;                   // 1 .. limits::kMaxPatternLevels
  double coarsest_period_px = 128;  // projector px
  double period_ratio = 2;          // > 1; 2: every level's wraps fall on the coarser levels' wraps
  // Saw-tooth: shift of level k, in fractions of its period (0 .. 1): frame
  // value at column x is the unshifted value at x + phase_offsets[k] * P_k.
  std::array<double, limits::kMaxPatternLevels> phase_offsets{};
  // Sinusoid: explicit periods (projector px, each >= 4) replace the level periods when num_periods > 0.
  int num_periods = 0;
  std::array<double, limits::kMaxPatternLevels> periods_px{};
  int shifts = 4;             // sinusoid: phase shifts per period, >= 3
  double amplitude_dn = 125;  // sinusoid: 127.5 +- this, 1 .. 127.5 (125: full swing, 2.5 DN margin)
  // Random: frames, generator seed, shortest period with signal power (projector px, >= 4).
  int frames = 10;
  std::uint32_t seed = 1;
  double min_period_px = 8;
  // Alias check (CheckPatternAlias): rectified camera px covered by one
  // projector px on the workpiece at the working distance (along the rows).
  // About rectified camera fx / projector fx; smaller is conservative (the
  // simulated rig has 1.49; measuring it on a head: docs/config.md).
  double image_px_per_projector_px = 1.25;
};

// Number of periods of a sawtooth or sinusoid sequence (0 for random).
int PatternPeriodCount(const PatternConfig& c);
// Period k (0 .. PatternPeriodCount-1) in projector px.
double PatternPeriod(const PatternConfig& c, int k);

// Frames of the sequence: 2 * levels, periods * shifts, or frames.
int PatternFrameCount(const PatternConfig& c);

// kOutOfRange naming the `patterns.<key>` that is wrong; checks that the
// sequence fits limits::kMaxPatternFrames.
Status ValidatePatterns(const PatternConfig& c);

// Saw-tooth phase offsets that keep the levels' wraps apart: level 0 at 0,
// each finer level's wraps in the middle of the largest gap left by the
// coarser levels' wraps within its period (for period_ratio 2: 0, 1/2, 1/2,
// ...: level k wraps halfway between the wraps of all coarser levels). Exact
// for integer ratios; for others a spread, since their wraps drift anyway.
std::array<double, limits::kMaxPatternLevels> StaggeredPhaseOffsets(int levels, double period_ratio);

// Writes frame `index` (0 .. PatternFrameCount-1) into `out` (projector-sized;
// column x of `out` is projector column x). Allocates for random patterns.
Status RenderPatternFrame(const PatternConfig& c, int index, MutableGray8 out);

// The similarity of two columns' temporal codes is their zero-mean normalized
// correlation as the matcher measures it: 2 a.b / (|a|^2 + |b|^2) for the
// zero-mean codes a, b (= 1 - |a - b|^2 / (|a|^2 + |b|^2), algo/sssd's
// 1 - C / (E_L + E_R); Pearson's correlation for codes of equal energy, less
// otherwise).
inline constexpr double kPatternRepeatSimilarity = 0.9;   // a repeat: this similar or more
inline constexpr double kPatternPeakEndSimilarity = 0.5;  // the main peak ends below this (a shallow
                                                          // dip inside a broad peak is no second peak)
inline constexpr int kMinPatternRepeatShiftPx = 4;        // the smallest shift that can be a repeat

// The smallest projector-column shift s >= kMinPatternRepeatShiftPx at which
// some window of columns x-r .. x+r (r = window_radius_px; 0: the column x
// alone) has a similarity (above, summed over the window as the matcher sums
// it) >= min_similarity with the window s columns away, beyond its main
// correlation peak (the similarity must have fallen below
// kPatternPeakEndSimilarity at a smaller shift first). For the power-of-two
// saw-tooth this is the edge of the exact repeat at the coarsest period (123
// px for 128). Computed from the frames rendered `projector_width` px wide;
// shifts up to max_shift_px (0: the whole width). +infinity when no shift in
// that span repeats. Configure time: allocates frames x width floats; a few ms
// (O(width x shifts x frames)).
Result<double> PatternRepeatDistance(const PatternConfig& c, int projector_width,
                                     double min_similarity = kPatternRepeatSimilarity, int max_shift_px = 0,
                                     int window_radius_px = 0);

// Refuses (kOutOfRange, one line naming the working range, the search width,
// the repeat distance and the key to change) patterns whose repeat distance,
// in image px (x image_px_per_projector_px), is within the matcher's search
// of num_disparities: a pixel could then match a column one repeat away.
// window_radius_px: the matcher's window radius (image px). projector_width
// <= 0 (a projector of unknown size) checks the widest one the head
// supports, limits::kMaxProjectorWidth. Configure time; allocates.
Status CheckPatternAlias(const PatternConfig& c, int projector_width, int num_disparities,
                         int window_radius_px, double near_mm, double far_mm);

}  // namespace seamhead
