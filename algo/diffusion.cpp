#include "algo/diffusion.h"

#include <cmath>
#include <cstring>
#include <utility>

#include "algo/core/clones.h"
#include "algo/sssd.h"

namespace seamhead {
namespace {

struct Coefficients {
  float inv_k2;    // 1 / K^2
  float max_step;  // px
};

// Flux into a from b: g(b - a) (b - a), zero if either is invalid or |b - a| > max_step (an invalid
// value, -1e9, keeps s * s finite). Written branch-free so that the row loops vectorize.
inline float Flux(float a, float b, float inv_k2, float max_step) {
  const float s = b - a;
  const bool pass = (a > -1.0e8f) & (b > -1.0e8f) & (std::fabs(s) <= max_step);
  return (pass ? s : 0.0f) / (1.0f + s * s * inv_k2);
}

// The row loops run in blocks of kBlock with a scalar tail: a fixed trip count lets the compiler
// vectorize them at -O2 too.
constexpr int kBlock = 8;

SH_CLONES void HorizontalFlux(const float* __restrict row, int n, const Coefficients& c,
                              float* __restrict out) {
  const float k2 = c.inv_k2, step = c.max_step;
  int x = 0;
  for (; x + kBlock < n; x += kBlock)
    for (int k = 0; k < kBlock; ++k) out[x + k] = Flux(row[x + k], row[x + k + 1], k2, step);
  for (; x + 1 < n; ++x) out[x] = Flux(row[x], row[x + 1], k2, step);
  out[n - 1] = 0.0f;
}

SH_CLONES void VerticalFlux(const float* __restrict row, const float* __restrict below, int n,
                            const Coefficients& c, float* __restrict out) {
  const float k2 = c.inv_k2, step = c.max_step;
  int x = 0;
  for (; x + kBlock <= n; x += kBlock)
    for (int k = 0; k < kBlock; ++k) out[x + k] = Flux(row[x + k], below[x + k], k2, step);
  for (; x < n; ++x) out[x] = Flux(row[x], below[x], k2, step);
}

// out[x] = row[x] + lambda (fh[x] - fh[x-1] + down[x] - up[x]). Every flux touching an invalid pixel
// is zero, so invalid values pass through unchanged without a test.
SH_CLONES void Update(const float* __restrict row, const float* __restrict fh, const float* __restrict up,
                      const float* __restrict down, int n, float lambda, float* __restrict out) {
  out[0] = row[0] + lambda * (fh[0] + down[0] - up[0]);
  int x = 1;
  for (; x + kBlock <= n; x += kBlock)
    for (int k = 0; k < kBlock; ++k)
      out[x + k] = row[x + k] + lambda * (fh[x + k] - fh[x + k - 1] + down[x + k] - up[x + k]);
  for (; x < n; ++x) out[x] = row[x] + lambda * (fh[x] - fh[x - 1] + down[x] - up[x]);
}

}  // namespace

Status ValidateDiffusionConfig(const DiffusionConfig& c) {
  if (c.iterations < 1 || c.iterations > 200)
    return Status::Error(Code::kOutOfRange, "diffusion.iterations %d outside [1, 200]", c.iterations);
  if (!(c.k_px > 0.0f) || !std::isfinite(c.k_px))
    return Status::Error(Code::kOutOfRange, "diffusion.k_px %g must be > 0", c.k_px);
  if (!(c.lambda > 0.0f && c.lambda <= 0.25f))
    return Status::Error(Code::kOutOfRange, "diffusion.lambda %g outside (0, 0.25]", c.lambda);
  if (!(c.max_step_px > 0.0f) || !std::isfinite(c.max_step_px))
    return Status::Error(Code::kOutOfRange, "diffusion.max_step_px %g must be > 0", c.max_step_px);
  return Status::Ok();
}

Status DisparityDiffusion::Configure(int width, int height) {
  if (width <= 0 || height <= 0)
    return Status::Error(Code::kInvalidArgument, "diffusion: size %dx%d", width, height);
  width_ = width;
  height_ = height;
  row_ = std::make_unique<float[]>(width);
  flux_h_ = std::make_unique<float[]>(width);
  flux_v_ = std::make_unique<float[]>(2 * static_cast<std::size_t>(width));
  return Status::Ok();
}

Status DisparityDiffusion::Apply(ImageView<float> d, const DiffusionConfig& config) {
  if (!config.enabled) return Status::Ok();
  SH_TRY(ValidateDiffusionConfig(config));
  if (!row_) return Status::Error(Code::kFailedPrecondition, "diffusion: not configured");
  if (d.width != width_ || d.height != height_ || !d.data)
    return Status::Error(Code::kInvalidArgument, "diffusion: disparity is %dx%d, configured %dx%d", d.width,
                         d.height, width_, height_);
  const int w = width_, h = height_;
  const Coefficients c{1.0f / (config.k_px * config.k_px), config.max_step_px};
  float* up = flux_v_.get();
  float* down = flux_v_.get() + w;
  float* row = row_.get();
  float* fh = flux_h_.get();
  for (int it = 0; it < config.iterations; ++it) {
    // Row y is read from row_ (its value before this iteration) while row y is overwritten;
    // rows below are untouched, the flux from the row above was computed before it changed.
    std::memset(up, 0, sizeof(float) * w);
    for (int y = 0; y < h; ++y) {
      std::memcpy(row, d.row(y), sizeof(float) * w);
      if (y + 1 < h) {
        VerticalFlux(row, d.row(y + 1), w, c, down);
      } else {
        std::memset(down, 0, sizeof(float) * w);
      }
      HorizontalFlux(row, w, c, fh);
      Update(row, fh, up, down, w, config.lambda, d.row(y));
      std::swap(up, down);
    }
  }
  return Status::Ok();
}

}  // namespace seamhead
