// Seam features in one rectified 8-bit image (uniformly lit frame): the dark, narrow gap of a butt seam.
// 1. bottom-hat B = closing(I) - I with a structuring element wider than the gap (algo/seam_morphology.h):
//    the gap becomes a bright ridge, wide dark areas and the lit surface stay near 0;
// 2. Canny edges of B (algo/seam_canny.h), then a binary closing of the edge map (bridges one-pixel
//    breaks along an edge);
// 3. per image row, edge pairs: an edge where B rises (gap begins) followed within the widest gap by one
//    where it falls (gap ends), the mean of B between them at least min_contrast above B just outside,
//    the width across the seam (row width times the cosine of the edge normal's angle to the row) in
//    [min_width_px, max_width_px] and the seam within max_angle_deg of the image columns (rows must
//    cross the seam: it is matched along rows, algo/seam_stereo.h); isolated edges and wider dark
//    areas give no pair; of overlapping pairs the one with the most contrast stays; a row keeps its
//    limits::kMaxSeamRowCandidates strongest pairs;
// 4. tracing down the rows: a pair continues the trace whose predicted centre (last centre + slope) is
//    within max_jump_px (plus a quarter of it per missed row) and whose width is similar, longer traces
//    choosing first; a trace that misses more than max_gap_rows rows ends; traces with fewer than
//    min_rows measured rows, or measured on less than min_fill of the rows they span, are dropped;
// 5. per trace, cubic smoothing splines x_left(y), x_right(y) (algo/seam_spline.h) through the subpixel
//    edges (vertex of the parabola through |gx| at the edge pixel and its row neighbours), one refit
//    without edge samples farther than outlier_px and without isolated samples at the ends, then one
//    sample per row (rows the trace missed are bridged by the splines, quality 0).
// Units px, rows; origin at the centre of the top-left pixel. Configure() allocates every buffer from
// the image size and limits.h; Detect() allocates nothing.
#pragma once

#include <cstdint>
#include <memory>
#include <span>

#include "algo/core/fixed_vector.h"
#include "algo/core/image.h"
#include "algo/core/status.h"
#include "algo/seam_canny.h"
#include "algo/seam_morphology.h"
#include "algo/seam_spline.h"
#include "config/limits.h"

namespace seamhead {

struct SeamFeatureConfig {
  StructuringElement bottom_hat{15, 15};  // wider (across the seam) than the widest gap
  CannyConfig canny{40, 100, false, 0};   // on the bottom-hat image
  StructuringElement edge_closing{1, 3};  // binary closing of the edge map; {1, 1} = none
  double min_width_px = 1.5;              // gap width across the seam
  double max_width_px = 10;
  double max_angle_deg = 60;  // seam direction vs the image columns, (0, 80]
  int min_contrast = 30;      // gap's mean bottom-hat level above the level beside its edges, [1, 255]
  double max_jump_px = 2;     // centre step per row beyond the predicted one
  int max_gap_rows = 10;      // rows a trace may miss, [0, 100]
  int min_rows = 30;          // rows a piece must have, [3, image height]
  double min_fill = 0.6;      // of the rows a piece spans, at least this fraction measured, [0, 1]
  double smoothing_rows = 4;  // smoothing-spline scale, rows, [0, 1000]
  double outlier_px = 1.0;    // edge samples this far from the first fit are left out of the second
};

Status ValidateSeamFeatureConfig(const SeamFeatureConfig& config);

struct SeamSample2D {
  float y = 0;                    // rectified row (integer value)
  float left_x = 0, right_x = 0;  // subpixel gap edges on this row, px
  float centre_x = 0;             // (left_x + right_x) / 2
  float slope = 0;                // d centre_x / d y
  float width_px = 0;             // across the seam: (right_x - left_x) / sqrt(1 + slope^2)
  float quality = 0;              // [0, 1]: 0 = row bridged by the splines, else min(1, contrast / 2 min)
};

struct SeamPiece2D {
  int first = 0;  // index of the first sample in SeamPieces2D::samples()
  int count = 0;  // samples, one per row from first_row
  int first_row = 0;
  int measured = 0;   // rows with an edge pair (quality > 0)
  float quality = 0;  // mean sample quality
  float rms_px = 0;   // edge residual rms against the splines (inliers)
};

// Fixed-capacity output: pieces ordered by their first row, samples ordered by row within a piece.
class SeamPieces2D {
 public:
  Status Configure(int max_samples = limits::kMaxSeamSamples);
  void clear() {
    pieces_.clear();
    used_ = 0;
  }
  std::span<const SeamPiece2D> pieces() const { return pieces_; }
  std::span<const SeamSample2D> samples(const SeamPiece2D& piece) const {
    return {samples_.get() + piece.first, static_cast<std::size_t>(piece.count)};
  }
  // The sample of `piece` on row y, or null.
  const SeamSample2D* AtRow(const SeamPiece2D& piece, int y) const {
    const int i = y - piece.first_row;
    return i >= 0 && i < piece.count ? samples_.get() + piece.first + i : nullptr;
  }
  int capacity() const { return capacity_; }
  // For building pieces (the detector, tests): room for `count` samples, or null when full.
  SeamSample2D* Append(int first_row, int count);
  SeamPiece2D& back() { return pieces_.back(); }
  int used() const { return used_; }

 private:
  FixedVector<SeamPiece2D, limits::kMaxSeamPieces> pieces_;
  std::unique_ptr<SeamSample2D[]> samples_;
  int capacity_ = 0, used_ = 0;
};

struct SeamDetectStats {
  int edge_pixels = 0;     // Canny edges before the closing
  int candidates = 0;      // edge pairs found in all rows
  int row_overflow = 0;    // pairs dropped because a row had more than limits::kMaxSeamRowCandidates
  int traces = 0;          // traces started
  int short_traces = 0;    // traces dropped for fewer than min_rows rows
  int outliers = 0;        // edge samples left out of the second spline fit
  int pieces = 0;          // pieces written
  int pieces_dropped = 0;  // accepted traces that did not fit the output capacity (shortest first)
};

class SeamDetector2D {
 public:
  Status Configure(int width, int height, const SeamFeatureConfig& config);
  // image: the configured size. out: configured SeamPieces2D, cleared first. No seam in the image is
  // not an error: out stays empty.
  Status Detect(Gray8 image, SeamPieces2D* out, SeamDetectStats* stats = nullptr);

  const SeamFeatureConfig& config() const { return config_; }
  // Intermediate images of the last Detect().
  Gray8 bottom_hat() const { return {bottom_hat_.data(), width_, height_, width_}; }
  Gray8 edges() const { return {closed_.data(), width_, height_, width_}; }
  Gray8 raw_edges() const { return {edges_.data(), width_, height_, width_}; }

 private:
  struct Candidate {
    float left_x, right_x, contrast, width;
    std::int32_t trace;
  };
  struct Trace {
    int first_row, last_row, count;
    float centre, slope, width;
  };
  void FindCandidates(int y, SeamDetectStats* stats);
  void TraceRow(int y, SeamDetectStats* stats);
  Status EmitPiece(const Trace& trace, int id, SeamPieces2D* out, SeamDetectStats* stats);

  SeamFeatureConfig config_;
  int width_ = 0, height_ = 0;
  Morphology morphology_;
  CannyDetector canny_;
  Image<std::uint8_t> bottom_hat_, edges_, closed_;
  std::unique_ptr<Candidate[]> candidates_;  // height * kMaxSeamRowCandidates
  std::unique_ptr<int[]> row_count_;         // height
  std::unique_ptr<Trace[]> traces_;          // height * kMaxSeamRowCandidates
  std::unique_ptr<int[]> active_, next_active_, order_;
  std::unique_ptr<int[]> row_edges_;  // width: edge pixels of one row, 2 x + (rising ? 1 : 0)
  int trace_count_ = 0, active_count_ = 0;
  std::unique_ptr<double[]> t_, xl_, xr_, wt_, contrast_;  // height
  SmoothingSpline left_, right_;
};

}  // namespace seamhead
