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

bool InImage(Gray8 im, const Eigen::Vector2d& p) {
  return p.x() >= 0 && p.y() >= 0 && p.x() <= im.width - 1 && p.y() <= im.height - 1;
}

// Edge lines (step 2b).
constexpr int kRingAngles = 120;       // 3 degree steps on the circles around the corner
constexpr int kRingBaseline = 5;       // step = ring[k + 5] - ring[k - 5]: across +-15 degrees
constexpr int kTrackHalf = 3;          // edge-point search +-3 px around the tracked edge
constexpr int kMaxEdgePoints = 100;    // edge_length_px <= 96
constexpr double kTipClearance = 3.0;  // px: edge points start this far from the corner (blurred tip)

struct EdgePoint {
  double t, s, g;  // major, minor coordinate from the corner (px), polarity-signed gradient (DN/px)
};

// Pixel value at major coordinate M, minor m (axis 0: x major, so (x, y) = (M, m); axis 1: (m, M)).
inline int Pixel(Gray8 im, int axis, int M, int m) {
  return axis == 0 ? im.row(m)[M] : im.row(M)[m];
}

// The polarity-signed central-difference gradient's maximum along the minor axis at major coordinate M,
// from the pixels mc - h - 1 .. mc + h + 1 themselves (no interpolation), interior to [mc - h, mc + h],
// Gaussian (log-parabola) peak interpolation: the edge's minor coordinate (px) and the peak's height
// (DN/px). false when the pixels leave the image or the maximum lies at the window's end.
bool AxisPeak(Gray8 im, int axis, int M, int mc, double polarity, int h, double* m, double* height) {
  const int major_size = axis == 0 ? im.width : im.height, minor_size = axis == 0 ? im.height : im.width;
  if (M < 0 || M >= major_size || mc - h - 1 < 0 || mc + h + 1 >= minor_size) return false;
  std::array<double, 2 * kTrackHalf + 1> g;
  int best = 0;
  for (int j = 0; j <= 2 * h; ++j) {
    const int q = mc - h + j;
    g[j] = polarity * 0.5 * (Pixel(im, axis, M, q + 1) - Pixel(im, axis, M, q - 1));
    if (g[j] > g[best]) best = j;
  }
  if (best == 0 || best == 2 * h || !(g[best] > 0)) return false;
  const double gm = g[best - 1], g0 = g[best], gp = g[best + 1];
  double sub = 0;
  if (gm > 0 && gp > 0) {
    const double lm = std::log(gm), l0 = std::log(g0), lp = std::log(gp);
    const double den = lm - 2 * l0 + lp;
    if (den < 0) sub = 0.5 * (lm - lp) / den;
  } else {
    const double den = gm - 2 * g0 + gp;
    if (den < 0) sub = 0.5 * (gm - gp) / den;
  }
  *m = mc - h + best + std::clamp(sub, -0.5, 0.5);
  *height = g0;
  return true;
}

struct LineFit {
  double a = 0, b = 0;                            // s = a + b t
  Eigen::Matrix2d cov = Eigen::Matrix2d::Zero();  // of (a, b)
  int inliers = 0;
};

// s = a + b t through the points, weighted by g² (the points' variance ~ noise² / g²), Tukey's biweight
// (c = 4.685 robust sigmas, IRLS); the covariance from the weighted residuals.
bool FitEdgeLine(const EdgePoint* p, int n, LineFit* out) {
  if (n < 5) return false;
  std::array<double, kMaxEdgePoints> w, r;
  for (int i = 0; i < n; ++i) w[i] = p[i].g * p[i].g;
  double a = 0, b = 0;
  Eigen::Matrix2d N;
  for (int iter = 0; iter < 6; ++iter) {
    N.setZero();
    Eigen::Vector2d rhs = Eigen::Vector2d::Zero();
    for (int i = 0; i < n; ++i) {
      N(0, 0) += w[i];
      N(0, 1) += w[i] * p[i].t;
      N(1, 1) += w[i] * p[i].t * p[i].t;
      rhs(0) += w[i] * p[i].s;
      rhs(1) += w[i] * p[i].t * p[i].s;
    }
    N(1, 0) = N(0, 1);
    const double det = N.determinant();
    if (!(det > 1e-12 * N(0, 0) * N(1, 1))) return false;
    const Eigen::Vector2d ab = N.inverse() * rhs;
    a = ab(0);
    b = ab(1);
    std::array<double, kMaxEdgePoints> sorted;
    for (int i = 0; i < n; ++i) {
      r[i] = p[i].s - (a + b * p[i].t);
      sorted[i] = std::abs(r[i]);
    }
    std::nth_element(sorted.begin(), sorted.begin() + n / 2, sorted.begin() + n);
    const double scale = std::max(1.4826 * sorted[n / 2], 0.02);
    const double c = 4.685 * scale;
    for (int i = 0; i < n; ++i) {
      const double u = r[i] / c;
      w[i] = std::abs(u) < 1 ? p[i].g * p[i].g * (1 - u * u) * (1 - u * u) : 0;
    }
  }
  // The final weights' normal equations and residual variance (weights ~ 1 / variance up to k).
  N.setZero();
  double chi2 = 0, gsum = 0;
  int m = 0;
  for (int i = 0; i < n; ++i) {
    r[i] = p[i].s - (a + b * p[i].t);
    if (w[i] <= 0) continue;
    ++m;
    N(0, 0) += w[i];
    N(0, 1) += w[i] * p[i].t;
    N(1, 1) += w[i] * p[i].t * p[i].t;
    chi2 += w[i] * r[i] * r[i];
    gsum += p[i].g * p[i].g;
  }
  N(1, 0) = N(0, 1);
  if (m < 5 || !(N.determinant() > 1e-12 * N(0, 0) * N(1, 1))) return false;
  // k: the variance of a point of unit gradient²; at least (0.01 px)² per point of mean gradient².
  const double k = std::max(chi2 / (m - 2), 1e-4 * gsum / m);
  // Residuals correlated along the edge (aliasing, shading, noise through the blur) count as fewer points:
  // n_eff = n (1 - rho) / (1 + rho) by their lag-1 autocorrelation rho.
  double c0 = 0, c1 = 0;
  int prev = -1;
  for (int i = 0; i < n; ++i) {
    if (w[i] <= 0) continue;
    c0 += r[i] * r[i];
    if (prev >= 0) c1 += r[i] * r[prev];
    prev = i;
  }
  const double rho = c0 > 0 ? std::clamp(c1 / c0, 0.0, 0.9) : 0.0;
  out->a = a;
  out->b = b;
  out->cov = k * (1 + rho) / (1 - rho) * N.inverse();
  out->inliers = m;
  return true;
}

// A straight edge leaving the corner p0 along u, in the axis frame nearer to it: minor - m0 = a + b (major
// - M0), (M0, m0) = p0 on the (axis 0: x, axis 1: y) major axis, one edge point per pixel column (or row)
// at a distance t_min .. t_max along u, tracked from the corner outward.
struct AxisLine {
  int axis = 0;
  LineFit fit;
  double span = 0;  // major-axis extent of the points, px
};

bool TraceEdge(Gray8 im, const Eigen::Vector2d& p0, const Eigen::Vector2d& u, double polarity, double t_min,
               double t_max, double min_g, AxisLine* out) {
  const int axis = std::abs(u.x()) >= std::abs(u.y()) ? 0 : 1;
  const double ua = u[axis], slope = u[1 - axis] / ua;
  const int dir = ua > 0 ? 1 : -1;
  // The step across the edge (+90 degrees from u) seen along +minor: n = (-u.y, u.x).
  const double pol = (axis == 0 ? dir : -dir) * polarity;
  const double M0 = p0[axis], m0 = p0[1 - axis];
  const double d0 = t_min * std::abs(ua), d1 = t_max * std::abs(ua);
  const int first = dir > 0 ? static_cast<int>(std::ceil(M0 + d0)) : static_cast<int>(std::floor(M0 - d0));
  std::array<EdgePoint, kMaxEdgePoints> pts;
  int n = 0;
  double m_last = m0 + slope * (first - M0), g_ref = 0;
  int M_last = first;
  for (int M = first; std::abs(M - M0) <= d1 && n < kMaxEdgePoints; M += dir) {
    // Along the ray until the edge is acquired (the start may be off by a px), then tracked.
    const double pred = n < 3 ? m0 + slope * (M - M0) : m_last + slope * (M - M_last);
    double m = 0, g = 0;
    if (!AxisPeak(im, axis, M, static_cast<int>(std::lround(pred)), pol, kTrackHalf, &m, &g)) break;
    if (std::abs(m - pred) > (n < 3 ? kTrackHalf - 0.5 : 1.0)) break;  // another structure
    if (g < min_g || (n >= 3 && g < 0.35 * g_ref)) break;              // the edge ends
    if (n < 3) g_ref = std::max(g_ref, g);
    pts[n++] = {M - M0, m - m0, g};
    m_last = m;
    M_last = M;
  }
  if (n < 5 || !FitEdgeLine(pts.data(), n, &out->fit)) return false;
  out->axis = axis;
  out->span = std::abs(pts[n - 1].t - pts[0].t);
  return true;
}

// The sampling-phase error left in a line of slope b (minor px per major px) fitted over `span` columns:
// the edge crosses the columns at q phases when b is near p/q, which drift apart by span |q b - p|; the
// error sigma / q, averaged over the drift's cycles. The worst over q = 1 .. 4.
double PhaseSigma(double sigma, double b, double span) {
  double worst = 0;
  for (int q = 1; q <= 4; ++q) {
    const double drift = std::abs(q * b - std::round(q * b));
    worst = std::max(worst, sigma / q / (1 + span * drift));
  }
  return worst;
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
  if (c.edge_length_px < 8 || c.edge_length_px > kMaxEdgePoints - 4)
    return Status::Error(Code::kOutOfRange, "corner: edge_length_px %d outside [8, %d]", c.edge_length_px,
                         kMaxEdgePoints - 4);
  if (!(c.min_edge_contrast_dn > 0))
    return Status::Error(Code::kOutOfRange, "corner: min_edge_contrast_dn %g must be > 0",
                         c.min_edge_contrast_dn);
  if (!(c.min_edge_angle_deg > 0 && c.min_edge_angle_deg < 90))
    return Status::Error(Code::kOutOfRange, "corner: min_edge_angle_deg %g outside (0, 90)",
                         c.min_edge_angle_deg);
  if (!(c.edge_phase_sigma_px >= 0 && c.edge_phase_sigma_px <= 1))
    return Status::Error(Code::kOutOfRange, "corner: edge_phase_sigma_px %g outside [0, 1]",
                         c.edge_phase_sigma_px);
  if (!(c.row_sigma_px > 0 && c.row_sigma_px <= 10))
    return Status::Error(Code::kOutOfRange, "corner: row_sigma_px %g outside (0, 10]", c.row_sigma_px);
  if (!(c.max_edge_shift_px > 0))
    return Status::Error(Code::kOutOfRange, "corner: max_edge_shift_px %g must be > 0", c.max_edge_shift_px);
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
  Result<Corner> c = Refine(image, Eigen::Vector2d(bx, by));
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
  out.forstner_px = out.position_px;
  out.forstner_covariance_px2 = out.covariance_px2;
  return out;
}

Result<Corner> CornerMeasurer::Refine(Gray8 image, const Eigen::Vector2d& start) const {
  SH_ASSIGN_OR_RETURN(Corner c, RefineAt(image, start));
  if (config_.refinement != CornerConfig::Refinement::kEdgeLines) return c;
  Result<Corner> e = RefineByEdges(image, c);
  return e.ok() ? *e : c;
}

Result<Corner> CornerMeasurer::RefineByEdges(Gray8 image, const Corner& forstner) const {
  SH_TRY(CheckImage(image, "the"));
  const Eigen::Vector2d p0 = forstner.forstner_px;
  if (!Finite(p0.x()) || !Finite(p0.y()))
    return Status::Error(Code::kInvalidArgument, "corner: non-finite start for the edge lines");
  // The edges leaving the corner: steps of the mean intensity over radii 4-7 px along the circles.
  std::array<double, kRingAngles> ring, step;
  for (int k = 0; k < kRingAngles; ++k) {
    const double phi = 2 * M_PI * k / kRingAngles;
    const Eigen::Vector2d dir(std::cos(phi), std::sin(phi));
    double sum = 0;
    for (int r = 4; r <= 7; ++r) {
      const Eigen::Vector2d q = p0 + r * dir;
      if (!InImage(image, q))
        return Status::Error(Code::kOutOfRange, "corner: (%.1f, %.1f) too near the border for the edges",
                             p0.x(), p0.y());
      sum += Bilinear(image, q.x(), q.y());
    }
    ring[k] = 0.25 * sum;
  }
  double strongest = 0;
  for (int k = 0; k < kRingAngles; ++k) {
    step[k] = ring[(k + kRingBaseline) % kRingAngles] - ring[(k + kRingAngles - kRingBaseline) % kRingAngles];
    strongest = std::max(strongest, std::abs(step[k]));
  }
  const double threshold = std::max(config_.min_edge_contrast_dn, 0.2 * strongest);
  struct Ray {
    double angle, step;
  };
  std::array<Ray, kMaxCornerEdges> rays;
  int num_rays = 0;
  for (int k = 0; k < kRingAngles; ++k) {
    const double v = std::abs(step[k]);
    if (v < threshold) continue;
    bool peak = true;  // the largest |step| of its sign within the baseline (ties: the first)
    for (int j = 1; j <= kRingBaseline && peak; ++j) {
      const double before = step[(k + kRingAngles - j) % kRingAngles] * (step[k] > 0 ? 1 : -1);
      const double after = step[(k + j) % kRingAngles] * (step[k] > 0 ? 1 : -1);
      peak = before < v && after <= v;
    }
    if (!peak) continue;
    const double sm = std::abs(step[(k + kRingAngles - 1) % kRingAngles]),
                 sp = std::abs(step[(k + 1) % kRingAngles]);
    const double den = sm - 2 * v + sp;
    const double sub = den < 0 ? std::clamp(0.5 * (sm - sp) / den, -0.5, 0.5) : 0.0;
    const Ray ray{2 * M_PI * (k + sub) / kRingAngles, step[k]};
    if (num_rays < kMaxCornerEdges) {
      rays[num_rays++] = ray;
      continue;
    }
    int weakest = 0;  // more than fit: the weakest gives way
    for (int j = 1; j < num_rays; ++j)
      if (std::abs(rays[j].step) < std::abs(rays[weakest].step)) weakest = j;
    if (std::abs(ray.step) > std::abs(rays[weakest].step)) rays[weakest] = ray;
  }
  if (num_rays < 2)
    return Status::Error(Code::kNotFound, "corner: (%.2f, %.2f): %d edge(s) around it, need two", p0.x(),
                         p0.y(), num_rays);

  // Each edge: subpixel points tracked out along the ray, one per pixel column (row), a robust line.
  Corner out = forstner;
  out.num_edges = 0;
  const double t_max = config_.edge_length_px;
  const double min_g = 0.2 * config_.min_edge_contrast_dn;
  struct Line {
    Eigen::Vector2d normal, direction;  // unit; normal . (q - p0) = offset on the line
    double offset;
    AxisLine fit;
    double contrast, phase_var;
  };
  std::array<Line, kMaxCornerEdges> lines;
  int num_lines = 0;
  for (int k = 0; k < num_rays; ++k) {
    const Eigen::Vector2d u(std::cos(rays[k].angle), std::sin(rays[k].angle));
    // Clear of the corner's tip and of every other edge within 90 degrees (its line crosses the window).
    double t_min = kTipClearance;
    for (int j = 0; j < num_rays; ++j) {
      if (j == k) continue;
      const double delta = std::abs(std::remainder(rays[j].angle - rays[k].angle, 2 * M_PI));
      if (delta < M_PI / 2)
        t_min = std::max(t_min, (kTrackHalf + 1 + kTipClearance) / std::tan(std::max(delta, 0.05)));
    }
    if (t_min > t_max - 6) continue;
    Line line;
    if (!TraceEdge(image, p0, u, rays[k].step > 0 ? 1 : -1, t_min, t_max, min_g, &line.fit)) continue;
    const double b = line.fit.fit.b, scale = std::sqrt(1 + b * b);
    const int dir = u[line.fit.axis] > 0 ? 1 : -1;
    if (line.fit.axis == 0) {
      line.normal = Eigen::Vector2d(-b, 1) / scale;
      line.direction = Eigen::Vector2d(dir, dir * b) / scale;
    } else {
      line.normal = Eigen::Vector2d(1, -b) / scale;
      line.direction = Eigen::Vector2d(dir * b, dir) / scale;
    }
    line.offset = line.fit.fit.a / scale;
    const double phase = PhaseSigma(config_.edge_phase_sigma_px, b, line.fit.span);
    line.phase_var = phase * phase;
    line.contrast = rays[k].step;
    lines[num_lines++] = line;
  }
  if (num_lines < 2)
    return Status::Error(Code::kNotFound, "corner: (%.2f, %.2f): %d straight edge(s) of %d, need two", p0.x(),
                         p0.y(), num_lines, num_rays);

  // Their weighted least-squares intersection; each line's offset variance where it passes the corner.
  const double min_sin = std::sin(config_.min_edge_angle_deg * M_PI / 180);
  bool spread = false;
  for (int i = 0; i < num_lines; ++i)
    for (int j = 0; j < i && !spread; ++j)
      spread = std::abs(lines[i].normal.x() * lines[j].normal.y() -
                        lines[i].normal.y() * lines[j].normal.x()) >= min_sin;
  if (!spread)
    return Status::Error(Code::kNotFound,
                         "corner: (%.2f, %.2f): the edges' lines are within %.0f degrees of each other",
                         p0.x(), p0.y(), config_.min_edge_angle_deg);
  Eigen::Matrix2d A;
  std::array<double, kMaxCornerEdges> var;
  Eigen::Vector2d rel = Eigen::Vector2d::Zero();  // the intersection - p0
  for (int pass = 0; pass < 2; ++pass) {          // the second with the variances where the lines meet
    A.setZero();
    Eigen::Vector2d rhs = Eigen::Vector2d::Zero();
    for (int i = 0; i < num_lines; ++i) {
      const Line& l = lines[i];
      const double t = rel[l.fit.axis];
      const Eigen::Matrix2d& c = l.fit.fit.cov;
      const double b = l.fit.fit.b;
      var[i] = (c(0, 0) + 2 * t * c(0, 1) + t * t * c(1, 1)) / (1 + b * b) + l.phase_var;
      A += l.normal * l.normal.transpose() / var[i];
      rhs += l.normal * l.offset / var[i];
    }
    rel = A.inverse() * rhs;
  }
  const Eigen::Vector2d x = p0 + rel;
  if (!x.allFinite() || (x - p0).norm() > config_.max_edge_shift_px)
    return Status::Error(
        Code::kNotFound,
        "corner: (%.2f, %.2f): the edges meet %.2f px away from Förstner's estimate (max %.2f)", p0.x(),
        p0.y(), (x - p0).norm(), config_.max_edge_shift_px);
  out.method = Corner::Method::kEdgeLines;
  out.position_px = x;
  out.covariance_px2 = A.inverse();
  const double floor2 = config_.min_sigma_px * config_.min_sigma_px;
  out.covariance_px2(0, 0) += floor2;
  out.covariance_px2(1, 1) += floor2;
  out.num_edges = num_lines;
  for (int i = 0; i < num_lines; ++i) {
    CornerEdge& e = out.edges[i];
    const Line& l = lines[i];
    e.direction = l.direction;
    e.residual_px = l.normal.dot(rel) - l.offset;
    e.point_px = x - l.normal * e.residual_px;
    e.sigma_px = std::sqrt(var[i]);
    e.contrast_dn = l.contrast;
    e.points = l.fit.fit.inliers;
  }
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
  const double xc = lc.position_px.x(), yc = lc.position_px.y();
  StereoCorner out;
  out.left = lc;
  if (!SamplePatch(left, xc, yc, patch_[0].get()))
    return Status::Error(Code::kOutOfRange,
                         "corner: (%.1f, %.1f): the %d px patch leaves the left image or is flat", xc, yc,
                         config_.patch_radius);
  double d_ncc = 0, ncc = 0, second = -1;
  if (!SearchRow(right, patch_[0].get(), xc, yc, min_d, max_d, false, &d_ncc, &ncc, &second))
    return Status::Error(Code::kNotFound,
                         "corner: (%.1f, %.1f): no disparity in [%g, %g] keeps the patch in the right image",
                         xc, yc, min_d, max_d);
  out.ncc = ncc;
  out.ncc_second = second;
  out.ncc_disparity_px = d_ncc;
  if (ncc < config_.min_ncc)
    return Status::Error(Code::kNotFound, "corner: (%.1f, %.1f): best correlation %.3f at d %.1f below %.3f",
                         xc, yc, ncc, d_ncc, config_.min_ncc);
  if (second > ncc - config_.min_ncc_margin)
    return Status::Error(Code::kNotFound,
                         "corner: (%.1f, %.1f): ambiguous match (correlation %.3f at d %.1f, another "
                         "peak %.3f)",
                         xc, yc, ncc, d_ncc, second);
  Result<Corner> rc = RefineAt(right, Eigen::Vector2d(xc - d_ncc, yc));
  if (!rc.ok()) return rc.status().WithContext("right image at d %.1f: ", d_ncc);
  out.right = *rc;
  if (lc.method == Corner::Method::kEdgeLines) {  // both by the same method
    Result<Corner> re = RefineByEdges(right, *rc);
    if (re.ok()) {
      out.right = *re;
    } else {
      out.left.method = Corner::Method::kForstner;
      out.left.position_px = lc.forstner_px;
      out.left.covariance_px2 = lc.forstner_covariance_px2;
    }
  }
  const double xl = out.left.position_px.x(), yl = out.left.position_px.y();
  const double xr = out.right.position_px.x(), yr = out.right.position_px.y();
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
  if (out.left.method == Corner::Method::kEdgeLines && out.right.method == Corner::Method::kEdgeLines) {
    // The row-consistent pair: both images' lines at once, (x_l, y_l, x_r, y_r) with the rows tied.
    Eigen::Matrix4d H = Eigen::Matrix4d::Zero();
    Eigen::Vector4d g = Eigen::Vector4d::Zero();
    const auto add = [&](const Corner& c, int o) {
      for (int i = 0; i < c.num_edges; ++i) {
        const CornerEdge& e = c.edges[i];
        const Eigen::Vector2d n(-e.direction.y(), e.direction.x());
        Eigen::Vector4d J = Eigen::Vector4d::Zero();
        J.segment<2>(o) = n;
        const double w = 1 / (e.sigma_px * e.sigma_px);
        H += w * J * J.transpose();
        g += w * J * n.dot(e.point_px - c.position_px);
      }
    };
    add(out.left, 0);
    add(out.right, 2);
    const Eigen::Vector4d J(0, -1, 0, 1);
    const double w = 1 / (config_.row_sigma_px * config_.row_sigma_px);
    H += w * J * J.transpose();
    g -= w * J * out.row_diff_px;
    const Eigen::Matrix4d C = H.inverse();
    const Eigen::Vector4d q = Eigen::Vector4d(xl, yl, xr, yr) + C * g;
    if (!q.allFinite() || !C.allFinite())
      return Status::Error(Code::kNotFound, "corner: (%.1f, %.1f): the edge lines define no pair", xl, yl);
    const double floor2 = config_.min_sigma_px * config_.min_sigma_px;
    out.left.position_px = q.head<2>();
    out.right.position_px = q.tail<2>();
    out.left.covariance_px2 = C.block<2, 2>(0, 0) + floor2 * Eigen::Matrix2d::Identity();
    out.right.covariance_px2 = C.block<2, 2>(2, 2) + floor2 * Eigen::Matrix2d::Identity();
    out.disparity_px = q(0) - q(2);
    out.sigma_disparity_px = std::sqrt(std::max(0.0, C(0, 0) + C(2, 2) - 2 * C(0, 2)) + 2 * floor2);
    out.rect_px = Eigen::Vector2d(q(0), 0.5 * (q(1) + q(3)));
    out.sigma_xy_px = Eigen::Vector2d(std::sqrt(C(0, 0) + floor2),
                                      std::sqrt(0.25 * (C(1, 1) + C(3, 3) + 2 * C(1, 3)) + 0.5 * floor2));
  } else {
    const double dy2 = 0.25 * out.row_diff_px * out.row_diff_px;
    const Eigen::Matrix2d& cl = out.left.covariance_px2;
    const Eigen::Matrix2d& cr = out.right.covariance_px2;
    out.sigma_disparity_px = std::sqrt(cl(0, 0) + cr(0, 0));
    out.rect_px = Eigen::Vector2d(xl, 0.5 * (yl + yr));
    out.sigma_xy_px = Eigen::Vector2d(std::sqrt(cl(0, 0)), std::sqrt(0.25 * (cl(1, 1) + cr(1, 1)) + dy2));
  }
  if (out.sigma_disparity_px > config_.max_sigma_disparity_px)
    return Status::Error(
        Code::kNotFound,
        "corner: (%.1f, %.1f): corner too weakly defined: disparity 1-sigma %.2f px above %.2f", xl, yl,
        out.sigma_disparity_px, config_.max_sigma_disparity_px);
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
    Result<Corner> lc = Refine(left, Eigen::Vector2d(c.x, c.y));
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
