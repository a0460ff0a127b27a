#include "algo/fit_quadric.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <limits>

namespace seamhead {
namespace {

using Vector10d = Eigen::Matrix<double, 10, 1>;
using Matrix10d = Eigen::Matrix<double, 10, 10>;
using Matrix9d = Eigen::Matrix<double, 9, 9>;
using Vector9d = Eigen::Matrix<double, 9, 1>;

Vector10d Monomials(const Eigen::Vector3d& p) {
  const double x = p.x(), y = p.y(), z = p.z();
  Vector10d v;
  v << x * x, y * y, z * z, x * y, x * z, y * z, x, y, z, 1.0;
  return v;
}

// Rows: d(monomial)/d(x, y, z).
Eigen::Matrix<double, 10, 3> MonomialGradients(const Eigen::Vector3d& p) {
  const double x = p.x(), y = p.y(), z = p.z();
  Eigen::Matrix<double, 10, 3> j;
  j << 2 * x, 0, 0,  //
      0, 2 * y, 0,   //
      0, 0, 2 * z,   //
      y, x, 0,       //
      z, 0, x,       //
      0, z, y,       //
      1, 0, 0,       //
      0, 1, 0,       //
      0, 0, 1,       //
      0, 0, 0;
  return j;
}

double Sampson(const Vector10d& q, const Eigen::Vector3d& p) {
  const double f = q.dot(Monomials(p));
  const double g = (MonomialGradients(p).transpose() * q).norm();
  if (!(g > 0)) return std::numeric_limits<double>::infinity();
  return std::fabs(f) / g;
}

}  // namespace

double QuadricFit::Value(const Eigen::Vector3d& p) const {
  return Eigen::Map<const Vector10d>(q).dot(Monomials(p));
}

Eigen::Vector3d QuadricFit::Gradient(const Eigen::Vector3d& p) const {
  return MonomialGradients(p).transpose() * Eigen::Map<const Vector10d>(q);
}

double QuadricFit::SampsonDistance(const Eigen::Vector3d& p) const {
  return Sampson(Eigen::Map<const Vector10d>(q), p);
}

Result<QuadricFit> FitQuadric(std::span<const Eigen::Vector3d> points, const QuadricOptions& options) {
  SH_TRY(ValidateRobustOptions(options.robust));
  if (!(options.ridge >= 0 && options.ridge < 1))
    return Status::Error(Code::kOutOfRange, "quadric fit: ridge %g outside [0, 1)", options.ridge);
  const std::size_t n = points.size();
  if (n < 9) return Status::Error(Code::kInvalidArgument, "quadric fit: %zu points, need at least 9", n);
  Eigen::Vector3d c0 = Eigen::Vector3d::Zero();
  for (std::size_t i = 0; i < n; ++i) {
    if (!points[i].allFinite())
      return Status::Error(Code::kInvalidArgument, "quadric fit: point %zu is not finite", i);
    c0 += points[i];
  }
  c0 /= static_cast<double>(n);
  double s2 = 0;
  for (const Eigen::Vector3d& p : points) s2 += (p - c0).squaredNorm();
  const double s = std::sqrt(s2 / n);
  if (!(s > 1e-9)) return Status::Error(Code::kInvalidArgument, "quadric fit: the %zu points coincide", n);
  const double inv_s = 1.0 / s;

  Vector10d qn = Vector10d::Zero();  // quadric in normalized coordinates (p - c0) / s
  double threshold = std::numeric_limits<double>::infinity();
  double rms = 0;
  int inliers = 0;
  for (int round = 0; round <= options.robust.refits; ++round) {
    Matrix10d M = Matrix10d::Zero(), N = Matrix10d::Zero();
    int m = 0;
    for (const Eigen::Vector3d& p : points) {
      const Eigen::Vector3d u = (p - c0) * inv_s;
      if (round > 0 && Sampson(qn, u) * s > threshold) continue;
      const Vector10d v = Monomials(u);
      const Eigen::Matrix<double, 10, 3> j = MonomialGradients(u);
      M.noalias() += v.lazyProduct(v.transpose());
      N.noalias() += j.lazyProduct(j.transpose());
      ++m;
    }
    if (m < 9)
      return Status::Error(Code::kInvalidArgument, "quadric fit: %d of %zu points within %.3f mm, need 9", m,
                           n, threshold);
    // The constant term has no gradient: eliminate it (c = -m^T a / M99), leaving a 9x9 pencil.
    const Vector9d mc = M.block<9, 1>(0, 9);
    const Matrix9d A = M.topLeftCorner<9, 9>() - mc * mc.transpose() / M(9, 9);
    Matrix9d B = N.topLeftCorner<9, 9>();
    B.diagonal().array() += options.ridge * B.trace() / 9.0 + 1e-300;
    const Eigen::GeneralizedSelfAdjointEigenSolver<Matrix9d> ges(A, B,
                                                                 Eigen::ComputeEigenvectors | Eigen::Ax_lBx);
    if (ges.info() != Eigen::Success)
      return Status::Error(Code::kInvalidArgument, "quadric fit: the %d points do not span a surface", m);
    const Vector9d ev = ges.eigenvalues().cwiseMax(0.0);
    // ev(k) is the mean squared (Sampson) distance of the k-th best quadric, normalized units.
    const double best = std::sqrt(ev(0)) * s, second = std::sqrt(ev(1)) * s;
    if (second < std::max(2.0 * best, 0.5 * options.robust.min_threshold_mm))
      return Status::Error(Code::kInvalidArgument,
                           "quadric fit: %d points do not determine one quadric (a second one fits within "
                           "%.3f mm; planar or collinear?)",
                           m, second);
    const Vector9d a = ges.eigenvectors().col(0);
    qn.head<9>() = a;
    qn(9) = -mc.dot(a) / M(9, 9);
    qn.normalize();
    double sum2 = 0;
    int k = 0;
    for (const Eigen::Vector3d& p : points) {
      const double d = Sampson(qn, (p - c0) * inv_s) * s;
      if (round > 0 && d > threshold) continue;
      sum2 += d * d;
      ++k;
    }
    rms = std::sqrt(sum2 / std::max(k, 1));
    inliers = k;
    if (round < options.robust.refits) threshold = NextThreshold(options.robust, rms);
  }

  // Back to robot coordinates: with u = (p - c0) / s, s^2 f(u) = p^T A p + (s b - 2 A c0)^T p
  //   + c0^T A c0 - s b^T c0 + s^2 c.
  Eigen::Matrix3d Aq;
  Aq << qn(0), qn(3) / 2, qn(4) / 2,  //
      qn(3) / 2, qn(1), qn(5) / 2,    //
      qn(4) / 2, qn(5) / 2, qn(2);
  const Eigen::Vector3d bq(qn(6), qn(7), qn(8));
  const Eigen::Vector3d b = s * bq - 2.0 * Aq * c0;
  const double c = c0.dot(Aq * c0) - s * bq.dot(c0) + s * s * qn(9);
  Vector10d q;
  q << qn(0), qn(1), qn(2), qn(3), qn(4), qn(5), b(0), b(1), b(2), c;
  const double norm = q.norm();
  if (!(norm > 0) || !q.allFinite())
    return Status::Error(Code::kInternal, "quadric fit: non-finite coefficients");
  q /= norm;
  int imax = 0;
  q.cwiseAbs().maxCoeff(&imax);
  if (q(imax) < 0) q = -q;
  QuadricFit fit;
  {
    Eigen::Matrix4d Q;
    Q << qn(0), qn(3) / 2, qn(4) / 2, qn(6) / 2,  //
        qn(3) / 2, qn(1), qn(5) / 2, qn(7) / 2,   //
        qn(4) / 2, qn(5) / 2, qn(2), qn(8) / 2,   //
        qn(6) / 2, qn(7) / 2, qn(8) / 2, qn(9);
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix4d> es(Q, Eigen::EigenvaluesOnly);
    Eigen::Vector4d ev = es.eigenvalues().cwiseAbs();
    std::sort(ev.data(), ev.data() + 4);
    fit.rank_margin = ev(3) > 0 ? ev(1) / ev(3) : 0;
  }
  for (int i = 0; i < 10; ++i) fit.q[i] = q(i);
  fit.rms_mm = rms;
  fit.threshold_mm = threshold;
  fit.inliers = inliers;
  fit.centroid_mm = c0;
  return fit;
}

}  // namespace seamhead
