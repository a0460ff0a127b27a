#include "algo/bspline.h"

#include <algorithm>
#include <cmath>

#include "algo/seam_banded.h"

namespace seamhead {

namespace {

constexpr int kP = BSplineCurve::kDegree;
constexpr int kSubdivisions = 4;  // quadrature intervals per knot span

// 5-point Gauss-Legendre nodes and weights on [-1, 1].
constexpr double kGaussX[5] = {-0.9061798459386640, -0.5384693101056831, 0.0, 0.5384693101056831,
                               0.9061798459386640};
constexpr double kGaussW[5] = {0.2369268850561891, 0.4786286704993665, 0.5688888888888889, 0.4786286704993665,
                               0.2369268850561891};

int FindSpan(const BSplineCurve& c, double u) {
  const int n = c.count - 1;
  if (u >= c.knots[n + 1]) return n;
  if (u <= c.knots[kP]) return kP;
  int lo = kP, hi = n + 1;
  while (hi - lo > 1) {
    const int mid = (lo + hi) / 2;
    if (u < c.knots[mid])
      hi = mid;
    else
      lo = mid;
  }
  return lo;
}

// Non-zero basis functions N_{span-3..span} and their first nd derivatives at u (Piegl & Tiller A2.3).
void Basis(const double* U, int span, double u, int nd, double ders[3][kP + 1]) {
  double ndu[kP + 1][kP + 1], left[kP + 1], right[kP + 1], a[2][kP + 1];
  ndu[0][0] = 1;
  for (int j = 1; j <= kP; ++j) {
    left[j] = u - U[span + 1 - j];
    right[j] = U[span + j] - u;
    double saved = 0;
    for (int r = 0; r < j; ++r) {
      ndu[j][r] = right[r + 1] + left[j - r];
      const double temp = ndu[r][j - 1] / ndu[j][r];
      ndu[r][j] = saved + right[r + 1] * temp;
      saved = left[j - r] * temp;
    }
    ndu[j][j] = saved;
  }
  for (int j = 0; j <= kP; ++j) ders[0][j] = ndu[j][kP];
  for (int r = 0; r <= kP; ++r) {
    int s1 = 0, s2 = 1;
    a[0][0] = 1;
    for (int k = 1; k <= nd; ++k) {
      double d = 0;
      const int rk = r - k, pk = kP - k;
      if (r >= k) {
        a[s2][0] = a[s1][0] / ndu[pk + 1][rk];
        d = a[s2][0] * ndu[rk][pk];
      }
      const int j1 = rk >= -1 ? 1 : -rk, j2 = r - 1 <= pk ? k - 1 : kP - r;
      for (int j = j1; j <= j2; ++j) {
        a[s2][j] = (a[s1][j] - a[s1][j - 1]) / ndu[pk + 1][rk + j];
        d += a[s2][j] * ndu[rk + j][pk];
      }
      if (r <= pk) {
        a[s2][k] = -a[s1][k - 1] / ndu[pk + 1][r];
        d += a[s2][k] * ndu[r][pk];
      }
      ders[k][r] = d;
      std::swap(s1, s2);
    }
  }
  int f = kP;
  for (int k = 1; k <= nd; ++k) {
    for (int j = 0; j <= kP; ++j) ders[k][j] *= f;
    f *= kP - k;
  }
}

double Speed(const BSplineCurve& c, double u) {
  Eigen::Vector3d d1;
  EvaluateBSpline(c, u, &d1);
  return d1.norm();
}

double Gauss(const BSplineCurve& c, double a, double b) {
  if (b <= a) return 0;
  const double h = 0.5 * (b - a), m = 0.5 * (a + b);
  double s = 0;
  for (int i = 0; i < 5; ++i) s += kGaussW[i] * Speed(c, m + h * kGaussX[i]);
  return s * h;
}

}  // namespace

Eigen::Vector3d EvaluateBSpline(const BSplineCurve& c, double u, Eigen::Vector3d* d1, Eigen::Vector3d* d2) {
  if (c.count < kP + 1) {
    if (d1) d1->setZero();
    if (d2) d2->setZero();
    return Eigen::Vector3d::Zero();
  }
  u = std::clamp(u, 0.0, 1.0);
  const int span = FindSpan(c, u);
  const int nd = d2 ? 2 : d1 ? 1 : 0;
  double ders[3][kP + 1];
  Basis(c.knots, span, u, nd, ders);
  Eigen::Vector3d p = Eigen::Vector3d::Zero(), q = Eigen::Vector3d::Zero(), r = Eigen::Vector3d::Zero();
  for (int j = 0; j <= kP; ++j) {
    const Eigen::Vector3d& P = c.control[span - kP + j];
    p += ders[0][j] * P;
    if (nd >= 1) q += ders[1][j] * P;
    if (nd >= 2) r += ders[2][j] * P;
  }
  if (d1) *d1 = q;
  if (d2) *d2 = r;
  return p;
}

Eigen::Vector3d BSplineTangent(const BSplineCurve& c, double u) {
  Eigen::Vector3d d1;
  EvaluateBSpline(c, u, &d1);
  const double n = d1.norm();
  return n > 1e-12 ? Eigen::Vector3d(d1 / n) : Eigen::Vector3d::UnitX();
}

double BSplineArcLength(const BSplineCurve& c, double u0, double u1) {
  if (c.count < kP + 1) return 0;
  u0 = std::clamp(u0, 0.0, 1.0);
  u1 = std::clamp(u1, 0.0, 1.0);
  if (u1 <= u0) return 0;
  double s = 0;
  for (int k = kP; k < c.count; ++k) {
    const double a = std::max(u0, c.knots[k]), b = std::min(u1, c.knots[k + 1]);
    if (b <= a) continue;
    const double h = (b - a) / kSubdivisions;
    for (int i = 0; i < kSubdivisions; ++i) s += Gauss(c, a + i * h, a + (i + 1) * h);
  }
  return s;
}

Status ResampleByArcLength(const BSplineCurve& c, double spacing, std::span<PathSample> out, int* count) {
  if (count) *count = 0;
  if (!(spacing >= 0.01 && spacing <= 1000))
    return Status::Error(Code::kInvalidArgument, "resample: spacing %g mm outside [0.01, 1000]", spacing);
  if (c.count < kP + 1) return Status::Error(Code::kInvalidArgument, "resample: empty curve");
  int n = 0;
  double s_start = 0, target = 0;
  auto emit = [&](double u, double s) {
    if (n >= static_cast<int>(out.size())) return false;
    PathSample& p = out[n++];
    p.u = u;
    p.s_mm = s;
    p.position_mm = EvaluateBSpline(c, u);
    p.tangent = BSplineTangent(c, u);
    return true;
  };
  for (int k = kP; k < c.count; ++k) {
    const double a = c.knots[k], b = c.knots[k + 1];
    if (b <= a) continue;
    const double h = (b - a) / kSubdivisions;
    for (int i = 0; i < kSubdivisions; ++i) {
      const double ua = a + i * h, ub = a + (i + 1) * h;
      const double len = Gauss(c, ua, ub);
      const bool last = k == c.count - 1 && i == kSubdivisions - 1;
      while (target <= s_start + len + (last ? 1e-9 : 0.0)) {
        // Newton on s(u) = s_start + integral_ua^u |C'| = target, from linear interpolation.
        double u = len > 0 ? ua + (target - s_start) / len * (ub - ua) : ua;
        for (int it = 0; it < 4; ++it) {
          const double f = s_start + Gauss(c, ua, u) - target, d = Speed(c, u);
          if (!(d > 1e-12)) break;
          u = std::clamp(u - f / d, ua, ub);
          if (std::abs(f) < 1e-10) break;
        }
        if (!emit(u, target)) {
          if (count) *count = n;
          return Status::Error(
              Code::kResourceExhausted, "resample: a %.1f mm curve at %g mm needs more than %zu samples",
              c.length_mm > 0 ? c.length_mm : BSplineArcLength(c, 0, 1), spacing, out.size());
        }
        target = n * spacing;
      }
      s_start += len;
    }
  }
  if (count) *count = n;
  return Status::Ok();
}

Status ValidateBSplineFitConfig(const BSplineFitConfig& c) {
  if (!(c.control_spacing_mm > 0 && c.control_spacing_mm <= 1000))
    return Status::Error(Code::kOutOfRange, "b-spline fit: control_spacing_mm %g outside (0, 1000]",
                         c.control_spacing_mm);
  if (c.max_control_points < kP + 1 || c.max_control_points > BSplineCurve::kMaxControl)
    return Status::Error(Code::kOutOfRange, "b-spline fit: max_control_points %d outside [4, %d]",
                         c.max_control_points, BSplineCurve::kMaxControl);
  if (!(c.smoothing_mm >= 0 && c.smoothing_mm <= 1000))
    return Status::Error(Code::kOutOfRange, "b-spline fit: smoothing_mm %g outside [0, 1000]",
                         c.smoothing_mm);
  if (c.parameter_corrections < 0 || c.parameter_corrections > 10)
    return Status::Error(Code::kOutOfRange, "b-spline fit: parameter_corrections %d outside [0, 10]",
                         c.parameter_corrections);
  return Status::Ok();
}

Status BSplineFitter::Configure(int max_points) {
  if (max_points < kP + 1 || max_points > 1 << 22)
    return Status::Error(Code::kInvalidArgument, "b-spline fit: capacity %d points", max_points);
  capacity_ = max_points;
  u_ = std::make_unique<double[]>(max_points);
  chord_ = std::make_unique<double[]>(max_points);
  band_ = std::make_unique<double[]>(static_cast<std::size_t>(BSplineCurve::kMaxControl) * (kP + 1));
  rhs_ = std::make_unique<double[]>(static_cast<std::size_t>(BSplineCurve::kMaxControl) * 3);
  return Status::Ok();
}

Status BSplineFitter::Solve(std::span<const Eigen::Vector3d> pts, double lambda, BSplineCurve* c) {
  const int m = c->count, b = kP;
  double* band = band_.get();
  double* rhs = rhs_.get();
  std::fill(band, band + m * (b + 1), 0.0);
  std::fill(rhs, rhs + m * 3, 0.0);
  for (std::size_t i = 0; i < pts.size(); ++i) {
    const int span = FindSpan(*c, u_[i]);
    double ders[3][kP + 1];
    Basis(c->knots, span, u_[i], 0, ders);
    for (int a = 0; a <= kP; ++a) {
      const int ra = span - kP + a;
      for (int bb = 0; bb <= a; ++bb) band[ra * (b + 1) + (a - bb)] += ders[0][a] * ders[0][bb];
      for (int k = 0; k < 3; ++k) rhs[ra * 3 + k] += ders[0][a] * pts[i][k];
    }
  }
  // Penalty: R_j = e_j (a_j P_j - (a_j + b_j) P_j+1 + b_j P_j+2), the control points of C'' (second divided
  // differences), each weighted by half its support, 1 / e_j.
  const double* U = c->knots;
  for (int j = 0; j + 2 < m && lambda > 0; ++j) {
    const double aj = 3 / (U[j + 4] - U[j + 1]), bj = 3 / (U[j + 5] - U[j + 2]),
                 ej = 2 / (U[j + 4] - U[j + 2]);
    const double d[3] = {ej * aj, -ej * (aj + bj), ej * bj};
    const double w = lambda / ej;
    for (int a = 0; a < 3; ++a)
      for (int bb = 0; bb <= a; ++bb) band[(j + a) * (b + 1) + (a - bb)] += w * d[a] * d[bb];
  }
  if (!band::Factor(band, m, b))
    return Status::Error(
        Code::kInvalidArgument,
        "b-spline fit: singular system (%d control points, knot spans without points); raise "
        "smoothing or control_spacing_mm",
        m);
  for (int k = 0; k < 3; ++k) band::Solve(band, m, b, rhs, 3, k);
  for (int j = 0; j < m; ++j) {
    c->control[j] = Eigen::Vector3d(rhs[j * 3], rhs[j * 3 + 1], rhs[j * 3 + 2]);
    if (!c->control[j].allFinite())
      return Status::Error(Code::kInternal, "b-spline fit: control point %d not finite", j);
  }
  return Status::Ok();
}

Status BSplineFitter::Fit(std::span<const Eigen::Vector3d> pts, const BSplineFitConfig& config,
                          BSplineCurve* c, BSplineFitStats* stats) {
  if (!u_) return Status::Error(Code::kFailedPrecondition, "b-spline fit: not configured");
  SH_TRY(ValidateBSplineFitConfig(config));
  if (!c) return Status::Error(Code::kInvalidArgument, "b-spline fit: no output curve");
  c->count = 0;
  c->length_mm = 0;
  const int n = static_cast<int>(pts.size());
  if (n < kP + 1) return Status::Error(Code::kInvalidArgument, "b-spline fit: %d points, need at least 4", n);
  if (n > capacity_)
    return Status::Error(Code::kResourceExhausted, "b-spline fit: %d points, capacity %d", n, capacity_);
  chord_[0] = 0;
  for (int i = 0; i < n; ++i) {
    if (!pts[i].allFinite())
      return Status::Error(Code::kInvalidArgument, "b-spline fit: point %d not finite", i);
    if (i > 0) chord_[i] = chord_[i - 1] + (pts[i] - pts[i - 1]).norm();
  }
  const double total = chord_[n - 1];
  if (!(total > 1e-6))
    return Status::Error(Code::kInvalidArgument, "b-spline fit: the %d points span %.3g mm", n, total);
  for (int i = 0; i < n; ++i) u_[i] = chord_[i] / total;

  const int m = std::clamp(static_cast<int>(std::lround(total / config.control_spacing_mm)) + kP, kP + 1,
                           std::min(config.max_control_points, n));
  c->count = m;
  double* U = c->knots;
  for (int j = 0; j <= kP; ++j) {
    U[j] = 0;
    U[m + j] = 1;
  }
  const int interior = m - kP - 1;
  for (int j = 1; j <= interior; ++j) U[kP + j] = static_cast<double>(j) / (interior + 1);
  if (config.knots == BSplineFitConfig::Knots::kAveraged && interior > 0) {
    const double dd = static_cast<double>(n) / (m - kP);
    bool increasing = true;
    double prev = 0;
    for (int j = 1; j <= interior && increasing; ++j) {
      const int i = static_cast<int>(j * dd);
      const double alpha = j * dd - i;
      const double k = (1 - alpha) * u_[std::max(0, i - 1)] + alpha * u_[std::min(n - 1, i)];
      increasing = k > prev + 1e-9 && k < 1 - 1e-9;
      if (increasing) U[kP + j] = prev = k;
    }
    if (!increasing)  // repeated parameters: uniform knots instead
      for (int j = 1; j <= interior; ++j) U[kP + j] = static_cast<double>(j) / (interior + 1);
  }
  // s^4 integral |d2C/ds2|^2 ds against the residuals per unit length: lambda = s^4 n / L^4 in u.
  const double sl = config.smoothing_mm / total;
  const double lambda = sl * sl * sl * sl * n;
  SH_TRY(Solve(pts, lambda, c));
  for (int round = 0; round < config.parameter_corrections; ++round) {
    for (int i = 1; i + 1 < n; ++i) {  // the end points keep u = 0 and 1: the curve ends where the data do
      double u = u_[i];
      for (int it = 0; it < 3; ++it) {
        Eigen::Vector3d d1, d2;
        const Eigen::Vector3d e = EvaluateBSpline(*c, u, &d1, &d2) - pts[i];
        const double f = e.dot(d1), df = d1.squaredNorm() + e.dot(d2);
        if (!(df > 1e-12)) break;
        u = std::clamp(u - f / df, 0.0, 1.0);
      }
      u_[i] = u;
    }
    SH_TRY(Solve(pts, lambda, c));
  }
  c->length_mm = BSplineArcLength(*c, 0, 1);
  if (stats) {
    double s2 = 0, mx = 0;
    for (int i = 0; i < n; ++i) {
      const double e = (EvaluateBSpline(*c, u_[i]) - pts[i]).norm();
      s2 += e * e;
      mx = std::max(mx, e);
    }
    stats->points = n;
    stats->control_points = m;
    stats->rms_mm = std::sqrt(s2 / n);
    stats->max_mm = mx;
  }
  return Status::Ok();
}

}  // namespace seamhead
