// Normalized spacetime SSD (SSSD) stereo matching over a sequence of
// rectified frame pairs.
//
// Method (after Davis et al. 2005 "Spacetime stereo" and the normalized SSSD
// of the thesis in shared/reference): each pixel's intensity sequence is
// normalized to zero temporal mean and unit temporal deviation, so gain and
// offset differences between the cameras (specular steel, vignetting,
// ambient light) cancel. The cost of disparity d at (x, y) is
//   C(x,y,d) = sum over window W, frames t of (nL(x',y',t) - nR(x'-d,y',t))^2
// computed in integer arithmetic as E_L + E_R - 2 * correlation. The winner
// takes all over [min_disparity, min_disparity + num_disparities); a
// left-right check removes occlusions and mismatches. The subpixel disparity
// is then refined on the normalized signals themselves (SubpixelMethod), not
// read off the cost curve, whose shape near the patterns' wraps is far from a
// parabola. Pixels whose temporal
// swing is below min_swing_dn (shadow, no projector light) or that saturate in
// more than max_clipped_fraction of their frames are rejected; those clipped
// in fewer are matched on the frames in which neither image clips. Nothing
// depends on which patterns were projected.
#pragma once

#include <cstdint>
#include <memory>
#include <span>

#include "algo/core/executor.h"
#include "algo/core/image.h"
#include "algo/core/status.h"

namespace seamhead {

inline constexpr float kInvalidDisparity = -1.0e9f;
inline bool IsValidDisparity(float d) {
  return d > -1.0e8f;
}

// The correlation kernel (the innermost loop). kAuto picks the best one the
// CPU has; the others force one (tests compare them bit for bit; kScalar is
// what a head without SSE2/AVX2, e.g. an ARM one, runs).
enum class SssdKernel { kAuto, kScalar, kSse2, kAvx2 };
const char* SssdKernelName(SssdKernel kernel);

// How the integer winner becomes a subpixel disparity.
//  kParabola: the vertex of the parabola through the costs at d-1, d, d+1.
//    Biased: near the patterns' wraps the cost is not parabolic, and the
//    vertex moves by up to a third of a pixel (noise-free simulated plate:
//    0.108 px RMS against the truth).
//  kSymmetricGradient: one Gauss-Newton step on the window's normalized
//    signals, with the shift split symmetrically between the images: the
//    residual nL(x) - nR(x - d) against the mean of both images' horizontal
//    gradients (central differences), delta = -sum(r g) / sum(g g) over the
//    window and all frames; a |delta| above half a pixel moves d by one and is
//    solved again. Exact for signals linear over +-1 px, no interpolation
//    (which would change the noise with the fraction: pixel locking). Samples
//    next to an unlit or saturated pixel in either image are left out. A
//    refinement that leaves the winner by more than a pixel rejects the match.
//    Noise-free plate: 0.028 px RMS.
enum class SubpixelMethod { kParabola, kSymmetricGradient };

struct SssdConfig {
  int window_radius = 2;      // window is (2r+1)^2 px, r in 0..limits::kMaxWindowRadius
  int min_disparity = 0;      // px, may be negative on verged rigs
  int num_disparities = 128;  // search width, px
  int min_swing_dn = 10;      // temporal max - min below this: unlit, rejected
  int saturation_dn = 250;    // any frame at or above this: saturated, rejected
  int lr_tolerance_px = 1;    // |d_left - d_right| allowed by the consistency check
  // Window correlation 1 - C / (E_L + E_R) of the best match must reach this
  // (1 = identical normalized signals); lower matches are rejected.
  double min_correlation = 0.5;
  // The best cost must beat every cost more than 1 px away by this many
  // percent of the window energy; otherwise the match is ambiguous.
  double uniqueness_percent = 0.0;
  // Radius of the neighbourhood whose RMS temporal deviation normalizes each
  // pixel: -1 normalizes every pixel by its own deviation; >= 0 uses the
  // (2k+1)^2 neighbourhood, so gain and offset still cancel locally while
  // low-contrast (noisier) pixels weigh less.
  int normalize_radius = 2;
  SubpixelMethod subpixel = SubpixelMethod::kSymmetricGradient;
  // With kSymmetricGradient: the pixel's own temporal correlation with the
  // right image at its disparity must reach this. A window that straddles a
  // depth edge can match well on its other part (the background seen beside
  // a box's edge) while its centre pixel lies on the box: such matches are
  // off by the whole depth step and are rejected here.
  double min_centre_correlation = 0.8;
  // Neighbouring valid disparities that differ by more than this (per pixel
  // of distance) mark a depth edge; every pixel whose window holds the edge's
  // far (background) side is rejected (0: off): background windows beside a
  // foreground edge match the foreground, off by the whole step. Marks a band
  // of window_radius px of background along depth edges invalid rather than
  // wrong; the foreground keeps its edge, slanted surfaces stay.
  double max_window_step_px = 2.0;
  // With kSymmetricGradient: a match is rejected when the two windows (and
  // one column beside each) hold more than this many unlit or saturated
  // pixels together. Their zeros meet real values in the other image and
  // bias the cost, by whole pixels next to a highlight clipped in one camera.
  int max_flagged_near = 5;
  // With kSymmetricGradient: a pixel clipped (at or above saturation_dn) in
  // at most this fraction of its frames is not rejected but matched on the
  // frames in which neither image clips: its mean and deviation come from its
  // unclipped frames, its clipped samples are 0 in the integer search, whose
  // cost gets the partner's unpaired energy back (the SSD of the common frames;
  // the correlation it is tested against still counts that energy, so
  // min_correlation is slightly looser there), and the subpixel step, the
  // centre check, the slanted window, the noise guard and the fill leave every
  // frame clipped in either image out and normalize both pixels again over the
  // common frames (a temporal ZNCC there). Above it the pixel is saturated (0:
  // any clipped frame saturates it).
  double max_clipped_fraction = 0.25;
  // With kSymmetricGradient: where the surface is slanted, the window's
  // pixels lie at different disparities and one shift for the whole window
  // is biased, most at the patterns' sharp wraps (a 45 degree plate: 0.2 px
  // RMS against 0.06 px fronto-parallel). A pixel whose local disparity
  // slope (a plane fitted to the first pass's disparities around it) reaches
  // this many px per px in x or y is solved again with a slanted window: each
  // window pixel is compared with the right image at its own disparity
  // (linear interpolation), Gauss-Newton on the disparity with the slope held
  // (0: off).
  double slant_min_slope = 0.1;
  // With slant_min_slope on: last, every valid pixel whose whole
  // (2R+1)^2 neighbourhood, R = this, is valid and within 0.25 px of its local
  // plane (one smooth surface: no depth edge, no outlier) is measured again
  // with a window of that size, by the same step as before (the symmetric
  // one-shift step, or the slanted window where the slope reaches
  // slant_min_slope). About 3x the samples at R = 4, so less noise where nothing
  // in the window speaks against it: the plate at 600 mm 0.059 -> 0.045 mm
  // RMS. On a curved surface one shift measures the window's mean disparity,
  // off the centre's by the mean of the curvature terms (3.3x the 5x5
  // window's at R = 4); that is estimated from the first pass over 3x the
  // window and subtracted. A move of more than half a pixel keeps the first
  // value. Removes no point. A pixel the noise guard rejected
  // (max_disparity_sigma_px) takes part with its value, as a neighbour and
  // itself: it is added back where the larger window measures it within that
  // deviation (hard_fillet's upright valid 0.80 -> 0.85, its points more than
  // 1 mm off 0.00100 -> 0.00093). 0..limits::kMaxWindowRadius; 0, or a value
  // not above window_radius, is off.
  int plane_window_radius = 4;
  // With slant_min_slope on: pixels left without a disparity but lit, next
  // to valid ones (within window_radius + 1 px: the image border, the bands
  // along depth edges and around highlights), are tried once more. Each
  // nearest valid neighbour in 8 directions proposes its local plane; a
  // slanted window on that neighbour's side of the pixel (inside both
  // images) refines it, and the pixel's own temporal correlation at the
  // result must reach this (the best proposal wins; 0: off).
  double fill_min_centre_correlation = 0.9;
  // With kSymmetricGradient: a disparity whose standard deviation, estimated
  // from the window's residual and gradient energy (s^2 / sum(g g) of the
  // Gauss-Newton step), exceeds this many px is rejected: too noisy to be a
  // measurement (dark or low-contrast steel, defocus). 0: off.
  double max_disparity_sigma_px = 0.09;
  SssdKernel kernel = SssdKernel::kAuto;
};

struct MatchStats {
  int valid = 0;          // pixels with a disparity
  int unlit = 0;          // left pixels rejected for too small a temporal swing
  int saturated = 0;      // left pixels rejected for saturation
  int partly_clipped = 0;  // left pixels clipped in some frames, matched on the others (max_clipped_fraction)
  int lr_rejected = 0;    // failed the left-right check
  int edge_rejected = 0;  // minimum at the edge of the search range, or unmatched
  int step_rejected = 0;  // window straddles a depth edge (max_window_step_px)
  int flagged_rejected = 0;  // too many unlit or saturated pixels in the windows (max_flagged_near)
  int weak_rejected = 0;  // correlation below min_correlation, not unique, refinement or centre check failed
  int slanted = 0;        // valid pixels solved again with a slanted window (slant_min_slope), of them
                          // some the one-shift refinement had rejected (no longer counted as weak)
  int filled = 0;         // rejected pixels measured from a neighbour's plane (fill_min_centre_correlation)
  int plane_window = 0;   // valid pixels measured again with the larger window (plane_window_radius)
  int noisy_rejected = 0;  // estimated standard deviation above max_disparity_sigma_px
};

// Why a left pixel has no disparity (SssdMatcher::reasons()), in the order
// the matcher tests them; kNone: measured. A stable code: the CLI writes it as
// rejected.png (docs/result.md) and the figures of docs/accuracy.md count it.
enum class Rejection : std::uint8_t {
  kNone = 0,
  kUnlit = 1,        // temporal swing below min_swing_dn
  kSaturated = 2,    // clipped in more frames than max_clipped_fraction allows
  kNoWindow = 3,     // its window or every candidate's lies outside an image (also unlit or saturated there)
  kRangeEdge = 4,    // best cost at the edge of the disparity range
  kWeak = 5,         // window correlation below min_correlation (or not unique)
  kLeftRight = 6,    // the right pixel's own best match does not point back, or it is unlit/saturated
  kFlagged = 7,      // the windows hold more than max_flagged_near unlit/saturated pixels
  kCentre = 8,       // refinement found no gradient or left the pixel, or its own correlation is low
  kStep = 9,         // its window straddles a depth edge (max_window_step_px)
  kNoisy = 10,       // estimated deviation above max_disparity_sigma_px
};
inline constexpr int kRejectionCount = 11;
// Short name of a reason ("none", "unlit", ..., "noisy"), as accuracy_table
// and docs/result.md write it; "unknown" for any other value.
const char* RejectionName(Rejection reason);

class SssdMatcher {
 public:
  // Allocates every buffer for images of width x height and up to max_frames
  // frames, split into `bands` horizontal bands that can run in parallel.
  // Call once at start-up.
  Status Configure(int width, int height, int max_frames, const SssdConfig& config, int bands = 1);

  // left[t], right[t]: rectified frames of the same size as configured.
  // disparity: x_left - x_right in px (float), kInvalidDisparity where none.
  // Runs its tasks on `executor` (serial if null). No allocation.
  Status Match(std::span<const Gray8> left, std::span<const Gray8> right, ImageView<float> disparity,
               MatchStats* stats, Executor* executor = nullptr);

  const SssdConfig& config() const { return config_; }
  // Per left pixel, why the last Match() left it without a disparity
  // (Rejection values; kNone where it has one).
  ImageView<const std::uint8_t> reasons() const { return {reason_.get(), width_, height_, width_}; }
  // The kernel Configure() chose (never kAuto).
  SssdKernel kernel() const { return kernel_; }
  // Tests only: false makes the plane window take GradientSums' exact path
  // everywhere instead of its row's cached window columns; both must agree.
  void SetWindowColumnsForTesting(bool on) { window_columns_ = on; }
  // Tests only: how many windows the last Match() summed from cached columns.
  int WindowColumnsUsedForTesting() const { return window_columns_used_; }

 private:
  struct Band {
    int y0 = 0, y1 = 0;  // output rows [y0, y1)
    std::unique_ptr<std::int32_t[]> colsum, acc, cost;
    std::unique_ptr<std::int32_t[]> rbest, rdisp, ldisp;  // right arrays are reversed (k = W-1-x)
    // plane_window_radius: per column of the current row, the one-shift
    // window column's sums (res g, g g) at disparity col_base[x], and its
    // flagged or clipped pixels (any != 0: the column needs the exact path).
    std::unique_ptr<float[]> col_rg, col_gg;
    std::unique_ptr<std::int32_t[]> col_base;
    std::unique_ptr<std::uint32_t[]> col_any;
    int columns_used = 0;  // windows summed from the cache in the last Match()
    int noisy_recovered = 0;
    MatchStats stats;
  };
  static void NormalizeTask(void* self, int camera);
  static void BandTask(void* self, int band);
  static void SlantTask(void* self, int band);
  // Solves the slanted pixels of a band's rows again (slant_min_slope); reads
  // the first pass from pass1_, writes out_.
  void RefineSlantedBand(Band& band);
  // Local disparity slope at (x, y) of disparity dc: a plane fitted to pass1_ around it; false without one.
  bool LocalSlope(int x, int y, float dc, float* sx, float* sy) const;
  // Gauss-Newton on the disparity of left pixel (x, y) with the window slanted
  // by (sx, sy) px per px, starting from d; false when it finds no gradient.
  // window_corr (may be null): 1 - C / (E_L + E_R) of the window at the last step.
  bool RefineSlanted(int x, int y, float sx, float sy, float* d, float* window_corr, float* sigma, int radius = -1,
                     int iterations = 3) const;
  static void FillTask(void* self, int band);
  // Tries the rejected lit pixels of a band's rows (and of the border rows
  // for the first and last band) from their neighbours (fill_min_centre_correlation).
  void FillBand(Band& band, bool first, bool last);
  // Rejects valid pixels whose window straddles a depth edge; returns how many.
  int RejectStepWindows();
  void Normalize(int camera);
  void UpdateColumns(int y_add, int y_sub, std::int32_t* colsum) const;
  void ClippedPairs(int y, int sign, std::int32_t* colsum) const;  // see sssd.cpp
  void MatchBand(Band& band);
  // Subpixel disparity of left pixel (x, y) around integer disparity d (see SubpixelMethod);
  // false when the window has no usable gradient.
  // sigma: the disparity's standard deviation estimated from the residual (px).
  bool RefineSymmetric(int x, int y, int d, float* disparity, float* sigma) const;
  // Temporal correlation of left pixel (x, y) alone with the right image at
  // x - disparity (linear interpolation), -1 when undefined.
  double CentreCorrelation(int x, int y, float disparity) const;
  // Sums of r g and g g over the window at integer disparity d.
  struct GnSums {
    double rg = 0, gg = 0, rr = 0;  // sum(res g), sum(g g), sum(res res)
    int n = 0;                      // samples
  };
  void GradientSums(int x, int y, int d, GnSums* sums, int radius = -1) const;
  void PlaneWindowBand(Band& band);
  // GradientSums' rg and gg at radius r (rr is left 0) from the band's cached
  // window columns of row y (PlaneWindowBand), summed column by column: the
  // same as GradientSums while the integer sums stay below 2^24, else up to
  // float rounding. False where a pixel near the window is flagged or clipped
  // or the window meets the border: GradientSums' exact path then.
  bool WindowColumnSums(Band& band, int x, int y, int d, int r, GnSums* out) const;
  static constexpr std::int32_t kNoColumn = INT32_MIN;
  static void PlaneWindowTask(void* self, int band);
  static float DisparitySigma(const GnSums& g, double scale);

  using UpdateKernel = void (*)(const std::int16_t*, const std::int16_t* const*, const std::int16_t*,
                                const std::int16_t* const*, int, int, std::int32_t*);
  SssdConfig config_;
  SssdKernel kernel_ = SssdKernel::kScalar;
  bool window_columns_ = true;
  int window_columns_used_ = 0;
  UpdateKernel update_ = nullptr;
  int width_ = 0, height_ = 0, max_frames_ = 0, frames_ = 0, pairs_ = 0;
  int nd_pad_ = 0;             // disparities rounded up to a multiple of 16
  int margin_ = 0, rrow_ = 0;  // reversed right row: margin and length (pairs)
  std::span<const Gray8> in_[2];
  ImageView<float> out_;
  // Left: [y][x][t] interleaved (frames padded to even). Right: [pair][y][k][2]
  // with reversed rows, two frames interleaved per element pair.
  std::unique_ptr<std::int16_t[]> nl_, nr_, zeros_;
  // Subpixel refinement: the right image's normalized values in the left's
  // layout [y][x][t] (not reversed), and per camera how many unlit or
  // saturated pixels the (2r+1) rows x (2r+3) columns around a pixel hold.
  std::unique_ptr<std::int16_t[]> nrl_;
  std::unique_ptr<std::uint8_t[]> near_flagged_[2];
  std::unique_ptr<std::uint8_t[]> near_clip_[2];  // the same count of partly clipped pixels
  std::unique_ptr<std::uint32_t[]> clip_[2];      // per pixel: bit t = frame t clipped (matched pixels only)
  std::unique_ptr<std::uint8_t[]> step_mask_;  // max_window_step_px: pixels to reject
  // slant_min_slope: the first pass's disparities, and the refined (or
  // parabola) disparity of matches the refinement or centre check rejected.
  std::unique_ptr<float[]> pass1_, cand_;
  std::unique_ptr<float[]> sigma_;  // kSymmetricGradient: each valid disparity's estimated deviation (px)
  std::unique_ptr<std::int32_t[]> energy_[2], energy_w_[2], erw_rev_;
  std::unique_ptr<std::uint8_t[]> flag_[2];
  std::unique_ptr<std::uint8_t[]> reason_;  // Rejection per left pixel
  std::unique_ptr<float[]> var_[2], mean_[2], tmpf_[2], rowf_[2];
  std::unique_ptr<std::int32_t[]> tmpi_[2], rowbuf_[2];
  std::unique_ptr<Band[]> bands_;
  int band_count_ = 0;
  MatchStats prep_stats_[2];
};

}  // namespace seamhead
