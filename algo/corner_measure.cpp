#include "algo/corner_measure.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <array>
#include <cmath>

namespace seamhead {

namespace {

constexpr int kMaxWindowRadius = 15;
constexpr int kMaxPatchRadius = 20;
constexpr int kMaxWindowSide = 2 * kMaxWindowRadius + 3;  // the window plus one px for the gradients

// Bilinear sample at (x, y); the caller keeps (x, y) inside [0, w-1] x [0, h-1].
inline float Bilinear(Gray8 im, double x, double y) {
  const int x0 = std::min(static_cast<int>(x), im.width - 2),
            y0 = std::min(static_cast<int>(y), im.height - 2);
  const float fx = static_cast<float>(x - x0), fy = static_cast<float>(y - y0);
  const std::uint8_t* r0 = im.row(y0) + x0;
  const std::uint8_t* r1 = r0 + im.stride;
  const float top = r0[0] + fx * (r0[1] - r0[0]);
  const float bottom = r1[0] + fx * (r1[1] - r1[0]);
  return top + fy * (bottom - top);
}

inline double MinEigenvalue2(double a, double b, double c) {
  const double h = 0.5 * (a - c);
  return 0.5 * (a + c) - std::sqrt(h * h + b * b);
}

bool Finite(double v) {
  return std::isfinite(v);
}

}  // namespace

double Corner::sigma_px() const {
  const double h = 0.5 * (covariance_px2(0, 0) - covariance_px2(1, 1));
  const double b = covariance_px2(0, 1);
  return std::sqrt(
      std::max(0.0, 0.5 * (covariance_px2(0, 0) + covariance_px2(1, 1)) + std::sqrt(h * h + b * b)));
}

Status ValidateCornerConfig(const CornerConfig& c) {
  if (c.response_radius < 1 || c.response_radius > 5)
    return Status::Error(Code::kOutOfRange, "corner: response_radius %d outside [1, 5]", c.response_radius);
  if (c.max_search_radius < 0 || c.max_search_radius > 100)
    return Status::Error(Code::kOutOfRange, "corner: max_search_radius %d outside [0, 100]",
                         c.max_search_radius);
  if (!(c.min_eigenvalue > 0))
    return Status::Error(Code::kOutOfRange, "corner: min_eigenvalue %g must be > 0", c.min_eigenvalue);
  if (c.window_radius < 2 || c.window_radius > kMaxWindowRadius)
    return Status::Error(Code::kOutOfRange, "corner: window_radius %d outside [2, %d]", c.window_radius,
                         kMaxWindowRadius);
  if (c.zero_zone < -1 || c.zero_zone > c.window_radius - 2)
    return Status::Error(Code::kOutOfRange, "corner: zero_zone %d outside [-1, window_radius - 2 = %d]",
                         c.zero_zone, c.window_radius - 2);
  if (c.max_iterations < 1 || c.max_iterations > 1000)
    return Status::Error(Code::kOutOfRange, "corner: max_iterations %d outside [1, 1000]", c.max_iterations);
  if (!(c.epsilon_px > 0 && c.epsilon_px <= 1))
    return Status::Error(Code::kOutOfRange, "corner: epsilon_px %g outside (0, 1]", c.epsilon_px);
  if (!(c.min_sigma_px >= 0 && c.min_sigma_px <= 10))
    return Status::Error(Code::kOutOfRange, "corner: min_sigma_px %g outside [0, 10]", c.min_sigma_px);
  if (c.patch_radius < 2 || c.patch_radius > kMaxPatchRadius)
    return Status::Error(Code::kOutOfRange, "corner: patch_radius %d outside [2, %d]", c.patch_radius,
                         kMaxPatchRadius);
  if (!(c.min_ncc > -1 && c.min_ncc < 1))
    return Status::Error(Code::kOutOfRange, "corner: min_ncc %g outside (-1, 1)", c.min_ncc);
  if (!(c.min_ncc_margin >= 0 && c.min_ncc_margin < 1))
    return Status::Error(Code::kOutOfRange, "corner: min_ncc_margin %g outside [0, 1)", c.min_ncc_margin);
  if (!(c.max_row_diff_px > 0 && c.max_peak_diff_px > 0 && c.max_lr_diff_px > 0))
    return Status::Error(Code::kOutOfRange,
                         "corner: max_row_diff_px, max_peak_diff_px, max_lr_diff_px must be > 0");
  if (c.nms_radius < 1 || c.nms_radius > 500)
    return Status::Error(Code::kOutOfRange, "corner: nms_radius %d outside [1, 500]", c.nms_radius);
  if (!(c.quality_level >= 0 && c.quality_level < 1))
    return Status::Error(Code::kOutOfRange, "corner: quality_level %g outside [0, 1)", c.quality_level);
  if (c.max_candidates < 1 || c.max_candidates > 1 << 20)
    return Status::Error(Code::kOutOfRange, "corner: max_candidates %d outside [1, 2^20]", c.max_candidates);
  if (c.max_attempts < 1)
    return Status::Error(Code::kOutOfRange, "corner: max_attempts %d, need at least 1", c.max_attempts);
  return Status::Ok();
}

Status CornerMeasurer::Configure(int width, int height, const CornerConfig& config) {
  SH_TRY(ValidateCornerConfig(config));
  const int margin =
      std::max({config.window_radius + 2, config.patch_radius + 2, config.response_radius + 2});
  if (width <= 2 * margin || height <= 2 * margin || width > 1 << 15 || height > 1 << 15)
    return Status::Error(Code::kInvalidArgument, "corner: image %dx%d too small or too large", width, height);
  config_ = config;
  width_ = width;
  height_ = height;
  const int block = 2 * config.response_radius + 1;
  ring_ = std::make_unique<float[]>(static_cast<std::size_t>(3) * block * width);
  colsum_ = std::make_unique<double[]>(static_cast<std::size_t>(3) * width);
  const int side = 2 * config.max_search_radius + 1;
  search_ = std::make_unique<float[]>(static_cast<std::size_t>(side) * side);
  response_ = std::make_unique<float[]>(static_cast<std::size_t>(width) * height);
  candidates_ = std::make_unique<Candidate[]>(config.max_candidates);
  const int patch = (2 * config.patch_radius + 1) * (2 * config.patch_radius + 1);
  patch_[0] = std::make_unique<float[]>(patch);
  patch_[1] = std::make_unique<float[]>(patch);
  ncc_ = std::make_unique<float[]>(width + 1);
  configured_ = true;
  return Status::Ok();
}

Status CornerMeasurer::CheckImage(Gray8 image, const char* what) const {
  if (!configured_) return Status::Error(Code::kFailedPrecondition, "corner: not configured");
  if (image.empty() || image.width != width_ || image.height != height_)
    return Status::Error(Code::kInvalidArgument, "corner: %s image is %dx%d, configured for %dx%d", what,
                         image.width, image.height, width_, height_);
  return Status::Ok();
}

void CornerMeasurer::MinEigen(Gray8 im, int x0, int y0, int x1, int y1, float* out, int stride) {
  const int r = config_.response_radius, block = 2 * r + 1;
  const int xa = x0 - r, xb = x1 + r;  // columns whose products are needed
  const int n = xb - xa + 1;
  double* sxx = colsum_.get();
  double* sxy = sxx + width_;
  double* syy = sxy + width_;
  std::fill(sxx, sxx + 3 * width_, 0.0);
  const double norm = 1.0 / (block * block);
  for (int yy = y0 - r; yy <= y1 + r; ++yy) {
    float* ring = ring_.get() + static_cast<std::size_t>(3) * width_ * ((yy - (y0 - r)) % block);
    const bool leaving = yy - (y0 - r) >= block;  // the ring row holds the row leaving the block
    const std::uint8_t* up = im.row(yy - 1);
    const std::uint8_t* mid = im.row(yy);
    const std::uint8_t* down = im.row(yy + 1);
    for (int k = 0; k < n; ++k) {
      const int x = xa + k;
      // Sobel / 8: DN per px.
      const float gx =
          ((up[x + 1] + 2 * mid[x + 1] + down[x + 1]) - (up[x - 1] + 2 * mid[x - 1] + down[x - 1])) * 0.125f;
      const float gy =
          ((down[x - 1] + 2 * down[x] + down[x + 1]) - (up[x - 1] + 2 * up[x] + up[x + 1])) * 0.125f;
      float* p = ring + 3 * k;
      if (leaving) {
        sxx[k] -= p[0];
        sxy[k] -= p[1];
        syy[k] -= p[2];
      }
      p[0] = gx * gx;
      p[1] = gx * gy;
      p[2] = gy * gy;
      sxx[k] += p[0];
      sxy[k] += p[1];
      syy[k] += p[2];
    }
    const int y = yy - r;  // output row, complete once yy = y + r
    if (y < y0) continue;
    float* o = out + static_cast<std::ptrdiff_t>(y - y0) * stride;
    double a = 0, b = 0, c = 0;
    for (int k = 0; k < block - 1; ++k) {
      a += sxx[k];
      b += sxy[k];
      c += syy[k];
    }
    for (int x = x0; x <= x1; ++x) {
      const int kin = x - xa + r, kout = x - xa - r;  // column entering, leftmost of the block
      a += sxx[kin];
      b += sxy[kin];
      c += syy[kin];
      o[x - x0] = static_cast<float>(std::max(0.0, MinEigenvalue2(a * norm, b * norm, c * norm)));
      a -= sxx[kout];
      b -= sxy[kout];
      c -= syy[kout];
    }
  }
}

Result<Corner> CornerMeasurer::RefineCorner(Gray8 image, const Eigen::Vector2d& click, int search_radius) {
  SH_TRY(CheckImage(image, "the"));
  if (search_radius < 0 || search_radius > config_.max_search_radius)
    return Status::Error(Code::kOutOfRange, "corner: search radius %d px outside [0, %d]", search_radius,
                         config_.max_search_radius);
  if (!Finite(click.x()) || !Finite(click.y()) || click.x() < -0.5 || click.y() < -0.5 ||
      click.x() > width_ - 0.5 || click.y() > height_ - 0.5)
    return Status::Error(Code::kOutOfRange, "corner: click (%.1f, %.1f) outside the %dx%d image", click.x(),
                         click.y(), width_, height_);
  // Start pixels must leave room for the response block and the refinement window.
  const int margin = std::max(config_.response_radius + 1, config_.window_radius + 2);
  const int cx = static_cast<int>(std::lround(click.x())), cy = static_cast<int>(std::lround(click.y()));
  const int x0 = std::max(cx - search_radius, margin), x1 = std::min(cx + search_radius, width_ - 1 - margin);
  const int y0 = std::max(cy - search_radius, margin),
            y1 = std::min(cy + search_radius, height_ - 1 - margin);
  if (x0 > x1 || y0 > y1)
    return Status::Error(
        Code::kOutOfRange,
        "corner: click (%.1f, %.1f) within %d px of the image border: no room for the window", click.x(),
        click.y(), margin);
  const int stride = x1 - x0 + 1;
  MinEigen(image, x0, y0, x1, y1, search_.get(), stride);
  float best = -1;
  int bx = cx, by = cy;
  const int r2 = search_radius * search_radius;
  for (int y = y0; y <= y1; ++y)
    for (int x = x0; x <= x1; ++x) {
      if ((x - cx) * (x - cx) + (y - cy) * (y - cy) > r2) continue;
      const float v = search_[static_cast<std::ptrdiff_t>(y - y0) * stride + (x - x0)];
      if (v > best) {
        best = v;
        bx = x;
        by = y;
      }
    }
  if (best < config_.min_eigenvalue)
    return Status::Error(Code::kNotFound,
                         "corner: no corner within %d px of (%.1f, %.1f): strongest response %.2f (DN/px)^2 "
                         "below %.2f",
                         search_radius, click.x(), click.y(), std::max(0.f, best), config_.min_eigenvalue);
  Result<Corner> c = RefineAt(image, Eigen::Vector2d(bx, by));
  if (!c.ok()) return c.status().WithContext("click (%.1f, %.1f): ", click.x(), click.y());
  c->response = best;
  return c;
}

Result<Corner> CornerMeasurer::RefineAt(Gray8 image, const Eigen::Vector2d& start) const {
  SH_TRY(CheckImage(image, "the"));
  const int w = config_.window_radius, side = 2 * w + 3;
  const double lo = w + 1, hi_x = width_ - 2 - (w + 1), hi_y = height_ - 2 - (w + 1);
  const auto inside = [&](const Eigen::Vector2d& p) {
    return p.x() >= lo && p.y() >= lo && p.x() <= hi_x && p.y() <= hi_y;
  };
  if (!Finite(start.x()) || !Finite(start.y()) || !inside(start))
    return Status::Error(Code::kOutOfRange, "corner: (%.1f, %.1f) too near the border for the %d px window",
                         start.x(), start.y(), w);
  std::array<float, kMaxWindowSide * kMaxWindowSide> patch;
  std::array<float, 2 * kMaxWindowRadius + 1> mask;
  for (int i = -w; i <= w; ++i)
    mask[i + w] = static_cast<float>(std::exp(-static_cast<double>(i * i) / (w * w)));
  const int zz = config_.zero_zone;
  const bool scharr = config_.gradient == CornerConfig::Gradient::kScharr;

  Corner out;
  out.start_px =
      Eigen::Vector2i(static_cast<int>(std::lround(start.x())), static_cast<int>(std::lround(start.y())));
  Eigen::Vector2d p = start;
  Eigen::Matrix2d N = Eigen::Matrix2d::Zero();
  Eigen::Matrix2d M = Eigen::Matrix2d::Zero();
  double wsum = 0;
  // One pass: sample the window at p, accumulate normal equations; `residuals` adds the sandwich term for
  // the step `s` already solved at this p.
  const auto accumulate = [&](const Eigen::Vector2d& at, Eigen::Vector2d* bb, const Eigen::Vector2d* s) {
    for (int j = 0; j < side; ++j)
      for (int i = 0; i < side; ++i)
        patch[j * side + i] = Bilinear(image, at.x() + (i - w - 1), at.y() + (j - w - 1));
    N.setZero();
    M.setZero();
    bb->setZero();
    wsum = 0;
    for (int j = -w; j <= w; ++j) {
      const float* row = patch.data() + (j + w + 1) * side + (w + 1);
      for (int i = -w; i <= w; ++i) {
        if (std::abs(i) <= zz && std::abs(j) <= zz) continue;
        const double m = mask[i + w] * mask[j + w];
        const float* q = row + i;
        double gx, gy;
        if (scharr) {  // (3, 10, 3) / 32 across, central difference along
          gx = (3 * (q[1 - side] - q[-1 - side]) + 10 * (q[1] - q[-1]) + 3 * (q[1 + side] - q[-1 + side])) /
               32.0;
          gy = (3 * (q[side - 1] - q[-side - 1]) + 10 * (q[side] - q[-side]) +
                3 * (q[side + 1] - q[-side + 1])) /
               32.0;
        } else {
          gx = 0.5 * (q[1] - q[-1]);
          gy = 0.5 * (q[side] - q[-side]);
        }
        const double gxx = m * gx * gx, gxy = m * gx * gy, gyy = m * gy * gy;
        N(0, 0) += gxx;
        N(0, 1) += gxy;
        N(1, 1) += gyy;
        (*bb)(0) += gxx * i + gxy * j;
        (*bb)(1) += gxy * i + gyy * j;
        wsum += m;
        if (s) {
          const double r = gx * ((*s)(0) - i) + gy * ((*s)(1) - j);
          const double mr = m * r;
          M(0, 0) += mr * mr * gx * gx;
          M(0, 1) += mr * mr * gx * gy;
          M(1, 1) += mr * mr * gy * gy;
        }
      }
    }
    N(1, 0) = N(0, 1);
    M(1, 0) = M(0, 1);
  };
  const auto solve = [&](const Eigen::Vector2d& bb, Eigen::Vector2d* s) {
    const double det = N(0, 0) * N(1, 1) - N(0, 1) * N(0, 1);
    if (!(det > 1e-12 * (N(0, 0) + N(1, 1)) * (N(0, 0) + N(1, 1)))) return false;
    *s = Eigen::Vector2d(N(1, 1) * bb(0) - N(0, 1) * bb(1), N(0, 0) * bb(1) - N(0, 1) * bb(0)) / det;
    return true;
  };
  Eigen::Vector2d bb, s;
  int it = 0;
  bool converged = false;
  for (; it < config_.max_iterations; ++it) {
    accumulate(p, &bb, nullptr);
    if (!solve(bb, &s))
      return Status::Error(Code::kNotFound,
                           "corner: no gradient structure at (%.2f, %.2f) (flat or one edge)", p.x(), p.y());
    const Eigen::Vector2d next = p + s;
    if (std::abs(next.x() - start.x()) > w || std::abs(next.y() - start.y()) > w || !inside(next))
      return Status::Error(Code::kNotFound,
                           "corner: refinement from (%.1f, %.1f) left the %d px window (no corner there)",
                           start.x(), start.y(), w);
    p = next;
    if (s.squaredNorm() < config_.epsilon_px * config_.epsilon_px) {
      converged = true;
      ++it;
      break;
    }
  }
  // The quality figures at the final estimate.
  accumulate(p, &bb, nullptr);
  if (!solve(bb, &s))
    return Status::Error(Code::kNotFound, "corner: no gradient structure at (%.2f, %.2f)", p.x(), p.y());
  accumulate(p, &bb, &s);
  out.position_px = p;
  out.iterations = it;
  out.converged = converged;
  out.min_eigenvalue = MinEigenvalue2(N(0, 0), N(0, 1), N(1, 1)) / wsum;
  if (out.min_eigenvalue < config_.min_eigenvalue)
    return Status::Error(
        Code::kNotFound,
        "corner: (%.2f, %.2f) is no corner: weakest gradient direction %.2f (DN/px)^2 below %.2f "
        "(an edge or flat)",
        p.x(), p.y(), out.min_eigenvalue, config_.min_eigenvalue);
  const Eigen::Matrix2d Ni = N.inverse();
  out.covariance_px2 = Ni * M * Ni;
  const double floor2 = config_.min_sigma_px * config_.min_sigma_px;
  out.covariance_px2(0, 0) += floor2;
  out.covariance_px2(1, 1) += floor2;
  return out;
}

bool CornerMeasurer::SamplePatch(Gray8 im, double x, double y, float* out) const {
  const int r = config_.patch_radius;
  if (x - r < 0 || y - r < 0 || x + r > width_ - 1 || y + r > height_ - 1) return false;
  double sum = 0;
  int k = 0;
  for (int j = -r; j <= r; ++j)
    for (int i = -r; i <= r; ++i) {
      out[k] = Bilinear(im, x + i, y + j);
      sum += out[k++];
    }
  const double mean = sum / k;
  double ss = 0;
  for (int i = 0; i < k; ++i) {
    out[i] = static_cast<float>(out[i] - mean);
    ss += static_cast<double>(out[i]) * out[i];
  }
  if (ss < 1e-6 * k) return false;  // flat patch
  const float inv = static_cast<float>(1.0 / std::sqrt(ss));
  for (int i = 0; i < k; ++i) out[i] *= inv;
  return true;
}

bool CornerMeasurer::SearchRow(Gray8 to, const float* ref, double x, double y, double min_d, double max_d,
                               bool reverse, double* best_d, double* best_ncc, double* second_ncc) {
  const int r = config_.patch_radius, n = (2 * r + 1) * (2 * r + 1);
  const int d0 = static_cast<int>(std::ceil(min_d)), d1 = static_cast<int>(std::floor(max_d));
  const int count = std::min(d1 - d0 + 1, width_ + 1);
  if (count <= 0) return false;
  float* patch = patch_[1].get();
  int best = -1;
  for (int k = 0; k < count; ++k) {
    const double xt = reverse ? x + (d0 + k) : x - (d0 + k);
    ncc_[k] = -2;
    if (!SamplePatch(to, xt, y, patch)) continue;
    double c = 0;
    for (int i = 0; i < n; ++i) c += static_cast<double>(ref[i]) * patch[i];
    ncc_[k] = static_cast<float>(c);
    if (best < 0 || ncc_[k] > ncc_[best]) best = k;
  }
  if (best < 0) return false;
  // Best other local maximum more than 2 px from the peak.
  float second = -1;
  for (int k = 0; k < count; ++k) {
    if (std::abs(k - best) <= 2 || ncc_[k] < -1) continue;
    const bool peak = (k == 0 || ncc_[k] >= ncc_[k - 1]) && (k == count - 1 || ncc_[k] >= ncc_[k + 1]);
    if (peak) second = std::max(second, ncc_[k]);
  }
  double sub = 0;
  if (best > 0 && best < count - 1 && ncc_[best - 1] > -1 && ncc_[best + 1] > -1) {
    const double a = ncc_[best - 1], b = ncc_[best], c = ncc_[best + 1];
    const double den = a - 2 * b + c;
    if (den < 0) sub = std::clamp(0.5 * (a - c) / den, -0.5, 0.5);
  }
  *best_d = d0 + best + sub;
  *best_ncc = ncc_[best];
  *second_ncc = second;
  return true;
}

Result<StereoCorner> CornerMeasurer::MatchAlongEpipolar(Gray8 left, Gray8 right, const Corner& lc,
                                                        double min_d, double max_d) {
  SH_TRY(CheckImage(left, "left"));
  SH_TRY(CheckImage(right, "right"));
  if (!Finite(min_d) || !Finite(max_d) || max_d < min_d || max_d - min_d > width_)
    return Status::Error(Code::kOutOfRange, "corner: disparity range [%g, %g] px invalid", min_d, max_d);
  const double xl = lc.position_px.x(), yl = lc.position_px.y();
  StereoCorner out;
  out.left = lc;
  if (!SamplePatch(left, xl, yl, patch_[0].get()))
    return Status::Error(Code::kOutOfRange,
                         "corner: (%.1f, %.1f): the %d px patch leaves the left image or is flat", xl, yl,
                         config_.patch_radius);
  double d_ncc = 0, ncc = 0, second = -1;
  if (!SearchRow(right, patch_[0].get(), xl, yl, min_d, max_d, false, &d_ncc, &ncc, &second))
    return Status::Error(Code::kNotFound,
                         "corner: (%.1f, %.1f): no disparity in [%g, %g] keeps the patch in the right image",
                         xl, yl, min_d, max_d);
  out.ncc = ncc;
  out.ncc_second = second;
  out.ncc_disparity_px = d_ncc;
  if (ncc < config_.min_ncc)
    return Status::Error(Code::kNotFound, "corner: (%.1f, %.1f): best correlation %.3f at d %.1f below %.3f",
                         xl, yl, ncc, d_ncc, config_.min_ncc);
  if (second > ncc - config_.min_ncc_margin)
    return Status::Error(Code::kNotFound,
                         "corner: (%.1f, %.1f): ambiguous match (correlation %.3f at d %.1f, another "
                         "peak %.3f)",
                         xl, yl, ncc, d_ncc, second);
  Result<Corner> rc = RefineAt(right, Eigen::Vector2d(xl - d_ncc, yl));
  if (!rc.ok()) return rc.status().WithContext("right image at d %.1f: ", d_ncc);
  out.right = *rc;
  const double xr = rc->position_px.x(), yr = rc->position_px.y();
  out.disparity_px = xl - xr;
  out.row_diff_px = yr - yl;
  if (std::abs(out.row_diff_px) > config_.max_row_diff_px)
    return Status::Error(Code::kNotFound, "corner: (%.1f, %.1f): right corner %.2f px off the row (max %.2f)",
                         xl, yl, out.row_diff_px, config_.max_row_diff_px);
  if (std::abs(out.disparity_px - d_ncc) > config_.max_peak_diff_px)
    return Status::Error(
        Code::kNotFound,
        "corner: (%.1f, %.1f): right corner at d %.2f, correlation peak at %.2f (max %.2f apart)", xl, yl,
        out.disparity_px, d_ncc, config_.max_peak_diff_px);
  // Left–right check: the right corner's patch back along the left row.
  double d_back = 0, ncc_back = 0, second_back = -1;
  if (!SamplePatch(right, xr, yr, patch_[0].get()) ||
      !SearchRow(left, patch_[0].get(), xr, yr, min_d, max_d, true, &d_back, &ncc_back, &second_back))
    return Status::Error(Code::kNotFound,
                         "corner: (%.1f, %.1f): the right corner's patch does not fit the images", xl, yl);
  out.lr_disparity_px = d_back;
  if (std::abs(d_back - out.disparity_px) > config_.max_lr_diff_px)
    return Status::Error(
        Code::kNotFound,
        "corner: (%.1f, %.1f): left-right check failed: back-matched d %.2f, corners' d %.2f", xl, yl, d_back,
        out.disparity_px);
  const double dy2 = 0.25 * out.row_diff_px * out.row_diff_px;
  const Eigen::Matrix2d& cl = lc.covariance_px2;
  const Eigen::Matrix2d& cr = rc->covariance_px2;
  out.sigma_disparity_px = std::sqrt(cl(0, 0) + cr(0, 0));
  if (out.sigma_disparity_px > config_.max_sigma_disparity_px)
    return Status::Error(
        Code::kNotFound,
        "corner: (%.1f, %.1f): corner too weakly defined: disparity 1-sigma %.2f px above %.2f", xl, yl,
        out.sigma_disparity_px, config_.max_sigma_disparity_px);
  out.rect_px = Eigen::Vector2d(xl, 0.5 * (yl + yr));
  out.sigma_xy_px = Eigen::Vector2d(std::sqrt(cl(0, 0)), std::sqrt(0.25 * (cl(1, 1) + cr(1, 1)) + dy2));
  return out;
}

Result<MeasuredPoint> CornerMeasurer::Triangulate(const Eigen::Matrix4d& Q,
                                                  const Eigen::Matrix4d& robot_from_rect, double x, double y,
                                                  double d, double sigma_d, const Eigen::Vector2d& sigma_xy) {
  if (!Q.allFinite() || !robot_from_rect.allFinite() || !Finite(x) || !Finite(y) || !Finite(d) ||
      !Finite(sigma_d) || !sigma_xy.allFinite())
    return Status::Error(Code::kInvalidArgument, "corner: non-finite input to the triangulation");
  const Eigen::Vector4d v(x, y, d, 1);
  const Eigen::Vector4d h = Q * v;
  const double w = h(3);
  if (!(w > 1e-12 * std::max(1.0, h.head<3>().norm())))
    return Status::Error(Code::kOutOfRange,
                         "corner: (%.1f, %.1f, d %.2f) lies at infinity or behind the camera", x, y, d);
  MeasuredPoint out;
  out.rect_mm = h.head<3>() / w;
  if (out.rect_mm.z() <= 0)
    return Status::Error(Code::kOutOfRange, "corner: (%.1f, %.1f, d %.2f) lies behind the camera", x, y, d);
  // p = a / w: dp/du_k = (Q[0:3, k] - p Q[3, k]) / w for u = (x, y, d).
  Eigen::Matrix3d J;
  for (int k = 0; k < 3; ++k) J.col(k) = (Q.block<3, 1>(0, k) - out.rect_mm * Q(3, k)) / w;
  const Eigen::Vector3d var(sigma_xy.x() * sigma_xy.x(), sigma_xy.y() * sigma_xy.y(), sigma_d * sigma_d);
  const Eigen::Matrix3d cov_rect = J * var.asDiagonal() * J.transpose();
  const Eigen::Matrix3d R = robot_from_rect.block<3, 3>(0, 0);
  out.position_mm = R * out.rect_mm + robot_from_rect.block<3, 1>(0, 3);
  out.covariance_mm2 = R * cov_rect * R.transpose();
  out.sigma_mm = std::sqrt(std::max(0.0, out.covariance_mm2.trace()));
  return out;
}

Result<MeasuredCorner> CornerMeasurer::Measure(Gray8 left, Gray8 right, const Eigen::Vector2d& click,
                                               int search_radius, double min_d, double max_d,
                                               const Eigen::Matrix4d& Q,
                                               const Eigen::Matrix4d& robot_from_rect) {
  SH_ASSIGN_OR_RETURN(const Corner lc, RefineCorner(left, click, search_radius));
  MeasuredCorner out;
  SH_ASSIGN_OR_RETURN(out.stereo, MatchAlongEpipolar(left, right, lc, min_d, max_d));
  const StereoCorner& s = out.stereo;
  SH_ASSIGN_OR_RETURN(out.point, Triangulate(Q, robot_from_rect, s.rect_px.x(), s.rect_px.y(), s.disparity_px,
                                             s.sigma_disparity_px, s.sigma_xy_px));
  return out;
}

Distance3D CornerMeasurer::Distance(const MeasuredPoint& a, const MeasuredPoint& b) {
  Distance3D out;
  const Eigen::Vector3d delta = b.position_mm - a.position_mm;
  out.distance_mm = delta.norm();
  const Eigen::Matrix3d c = a.covariance_mm2 + b.covariance_mm2;
  if (out.distance_mm > 1e-12) {
    const Eigen::Vector3d u = delta / out.distance_mm;
    out.sigma_mm = std::sqrt(std::max(0.0, u.dot(c * u)));
  } else {
    out.sigma_mm = std::sqrt(std::max(0.0, c.trace()));  // coincident: the spread in any direction
  }
  return out;
}

Result<Plane3D> CornerMeasurer::PlaneFrom3(const MeasuredPoint& p1, const MeasuredPoint& p2,
                                           const MeasuredPoint& p3) {
  const Eigen::Vector3d a = p2.position_mm - p1.position_mm, b = p3.position_mm - p1.position_mm;
  const Eigen::Vector3d n = a.cross(b);
  const double scale = std::max(a.squaredNorm(), b.squaredNorm());
  if (!(n.norm() > 1e-6 * scale))
    return Status::Error(Code::kInvalidArgument, "corner: the three points are collinear: no plane");
  Plane3D out;
  out.normal = n.normalized();
  out.offset_mm = out.normal.dot((p1.position_mm + p2.position_mm + p3.position_mm) / 3.0);
  const Eigen::Vector3d& u = out.normal;
  out.sigma_offset_mm = std::sqrt(std::max(
      0.0,
      (u.dot(p1.covariance_mm2 * u) + u.dot(p2.covariance_mm2 * u) + u.dot(p3.covariance_mm2 * u)) / 9.0));
  return out;
}

Result<int> CornerMeasurer::ProposeCorners(Gray8 left, Gray8 right, double min_d, double max_d,
                                           std::span<StereoCorner> out) {
  SH_TRY(CheckImage(left, "left"));
  SH_TRY(CheckImage(right, "right"));
  const int margin =
      std::max({config_.response_radius + 2, config_.window_radius + 3, config_.patch_radius + 2});
  const int x0 = margin, y0 = margin, x1 = width_ - 1 - margin, y1 = height_ - 1 - margin;
  const int stride = x1 - x0 + 1;
  float* resp = response_.get();
  MinEigen(left, x0, y0, x1, y1, resp, stride);
  float top = 0;
  for (int y = y0; y <= y1; ++y)
    for (int x = x0; x <= x1; ++x)
      top = std::max(top, resp[static_cast<std::ptrdiff_t>(y - y0) * stride + x - x0]);
  const float threshold =
      std::max(static_cast<float>(config_.min_eigenvalue), static_cast<float>(config_.quality_level) * top);
  // 3x3 maxima above the threshold; when more than fit, the weakest kept one is replaced.
  int n = 0, weakest = -1;
  for (int y = y0 + 1; y < y1; ++y) {
    const float* r = resp + static_cast<std::ptrdiff_t>(y - y0) * stride - x0;
    for (int x = x0 + 1; x < x1; ++x) {
      const float v = r[x];
      if (v < threshold) continue;
      if (!(v > r[x - 1] && v >= r[x + 1] && v > r[x - 1 - stride] && v > r[x - stride] &&
            v > r[x + 1 - stride] && v >= r[x - 1 + stride] && v >= r[x + stride] && v >= r[x + 1 + stride]))
        continue;
      if (n < config_.max_candidates) {
        candidates_[n++] = {v, x, y};
        continue;
      }
      if (weakest < 0)
        weakest = static_cast<int>(
            std::min_element(candidates_.get(), candidates_.get() + n,
                             [](const Candidate& a, const Candidate& b) { return a.response < b.response; }) -
            candidates_.get());
      if (v > candidates_[weakest].response) {
        candidates_[weakest] = {v, x, y};
        weakest = -1;
      }
    }
  }
  std::sort(candidates_.get(), candidates_.get() + n,
            [](const Candidate& a, const Candidate& b) { return a.response > b.response; });
  // Greedy: strongest first; a candidate near an earlier one (tried or accepted) is suppressed.
  const int nms2 = config_.nms_radius * config_.nms_radius;
  int written = 0, tried = 0;
  for (int i = 0; i < n && written < static_cast<int>(out.size()) && tried < config_.max_attempts; ++i) {
    Candidate& c = candidates_[i];
    bool suppressed = false;
    for (int k = 0; k < i && !suppressed; ++k) {
      const Candidate& e = candidates_[k];
      if (e.response < 0) continue;  // itself suppressed: suppresses nothing
      suppressed = (e.x - c.x) * (e.x - c.x) + (e.y - c.y) * (e.y - c.y) < nms2;
    }
    if (suppressed) {
      c.response = -1;
      continue;
    }
    ++tried;
    Result<Corner> lc = RefineAt(left, Eigen::Vector2d(c.x, c.y));
    if (!lc.ok()) continue;
    lc->response = c.response;
    bool near = false;
    for (int k = 0; k < written && !near; ++k)
      near = (out[k].left.position_px - lc->position_px).squaredNorm() < nms2;
    if (near) continue;
    Result<StereoCorner> m = MatchAlongEpipolar(left, right, *lc, min_d, max_d);
    if (!m.ok()) continue;
    out[written++] = *m;
  }
  return written;
}

}  // namespace seamhead
