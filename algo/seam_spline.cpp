#include "algo/seam_spline.h"

#include <algorithm>
#include <cmath>

#include "algo/seam_banded.h"

namespace seamhead {

Status SmoothingSpline::Configure(int max_points) {
  if (max_points < 2 || max_points > 1 << 24)
    return Status::Error(Code::kInvalidArgument, "smoothing spline: capacity %d points", max_points);
  capacity_ = max_points;
  t_ = std::make_unique<double[]>(max_points);
  g_ = std::make_unique<double[]>(max_points);
  gamma_ = std::make_unique<double[]>(max_points);
  band_ = std::make_unique<double[]>(3 * static_cast<std::size_t>(max_points));
  n_ = 0;
  return Status::Ok();
}

Status SmoothingSpline::Fit(const double* t, const double* y, const double* w, int n, double s) {
  if (!t_) return Status::Error(Code::kFailedPrecondition, "smoothing spline: not configured");
  n_ = 0;
  if (n < 2) return Status::Error(Code::kInvalidArgument, "smoothing spline: %d points, need at least 2", n);
  if (n > capacity_)
    return Status::Error(Code::kResourceExhausted, "smoothing spline: %d points, capacity %d", n, capacity_);
  if (!std::isfinite(s) || s < 0)
    return Status::Error(Code::kOutOfRange, "smoothing spline: smoothing scale %g must be >= 0", s);
  for (int i = 0; i < n; ++i) {
    if (!std::isfinite(t[i]) || !std::isfinite(y[i]) || (w && !(w[i] > 0 && std::isfinite(w[i]))))
      return Status::Error(Code::kInvalidArgument,
                           "smoothing spline: point %d is not finite or has weight <= 0", i);
    if (i > 0 && !(t[i] > t[i - 1]))
      return Status::Error(Code::kInvalidArgument,
                           "smoothing spline: t not increasing at point %d (%g after %g)", i, t[i], t[i - 1]);
  }
  const double lambda = s * s * s * s;
  for (int i = 0; i < n; ++i) {
    t_[i] = t[i];
    g_[i] = y[i];
    gamma_[i] = 0;
  }
  n_ = n;
  if (n == 2) return Status::Ok();
  auto iw = [&](int i) { return w ? 1.0 / w[i] : 1.0; };
  auto hh = [&](int i) { return t[i + 1] - t[i]; };
  auto qa = [&](int j) { return 1.0 / hh(j - 1); };
  auto qc = [&](int j) { return 1.0 / hh(j); };
  auto qb = [&](int j) { return -(qa(j) + qc(j)); };
  const int m = n - 2;
  double* band = band_.get();
  double* rhs = gamma_.get() + 1;  // gamma_1 .. gamma_{n-2}
  for (int i = 0; i < m; ++i) {
    const int j = i + 1;
    band[3 * i] = (hh(j - 1) + hh(j)) / 3 +
                  lambda * (qa(j) * qa(j) * iw(j - 1) + qb(j) * qb(j) * iw(j) + qc(j) * qc(j) * iw(j + 1));
    band[3 * i + 1] =
        i >= 1 ? hh(j - 1) / 6 + lambda * (qb(j - 1) * qa(j) * iw(j - 1) + qc(j - 1) * qb(j) * iw(j)) : 0;
    band[3 * i + 2] = i >= 2 ? lambda * qc(j - 2) * qa(j) * iw(j - 1) : 0;
    rhs[i] = qa(j) * y[j - 1] + qb(j) * y[j] + qc(j) * y[j + 1];
  }
  if (!band::Factor(band, m, 2))
    return Status::Error(Code::kInternal, "smoothing spline: system not positive definite (%d points)", n);
  band::Solve(band, m, 2, rhs, 1, 0);
  if (lambda > 0) {
    for (int i = 0; i < n; ++i) {
      double qg = 0;
      if (i - 1 >= 1) qg += qc(i - 1) * gamma_[i - 1];
      if (i >= 1 && i <= n - 2) qg += qb(i) * gamma_[i];
      if (i + 1 <= n - 2) qg += qa(i + 1) * gamma_[i + 1];
      g_[i] = y[i] - lambda * iw(i) * qg;
    }
  }
  for (int i = 0; i < n; ++i)
    if (!std::isfinite(g_[i]) || !std::isfinite(gamma_[i])) {
      n_ = 0;
      return Status::Error(Code::kInternal, "smoothing spline: solution not finite (%d points)", n);
    }
  return Status::Ok();
}

double SmoothingSpline::Eval(double t, double* slope) const {
  if (n_ == 0) {
    if (slope) *slope = 0;
    return 0;
  }
  if (n_ == 1) {
    if (slope) *slope = 0;
    return g_[0];
  }
  const double* tt = t_.get();
  if (t <= tt[0] || t >= tt[n_ - 1]) {
    const bool lo = t <= tt[0];
    const int i = lo ? 0 : n_ - 2;
    const double h = tt[i + 1] - tt[i];
    const double d = lo ? (g_[1] - g_[0]) / h - h * (2 * gamma_[0] + gamma_[1]) / 6
                        : (g_[i + 1] - g_[i]) / h + h * (gamma_[i] + 2 * gamma_[i + 1]) / 6;
    if (slope) *slope = d;
    return lo ? g_[0] + d * (t - tt[0]) : g_[n_ - 1] + d * (t - tt[n_ - 1]);
  }
  const int i = static_cast<int>(std::upper_bound(tt, tt + n_, t) - tt) - 1;
  const double h = tt[i + 1] - tt[i], a = t - tt[i], b = tt[i + 1] - t;
  const double g0 = g_[i], g1 = g_[i + 1], c0 = gamma_[i], c1 = gamma_[i + 1];
  const double bracket = (1 + a / h) * c1 + (1 + b / h) * c0;
  if (slope) *slope = (g1 - g0) / h - ((b - a) * bracket + a * b * (c1 - c0) / h) / 6;
  return (a * g1 + b * g0) / h - a * b * bracket / 6;
}

}  // namespace seamhead
