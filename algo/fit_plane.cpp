#include "algo/fit_plane.h"

#include <Eigen/Eigenvalues>
#include <cmath>
#include <limits>

namespace seamhead {

Result<PlaneFit> FitPlane(std::span<const Eigen::Vector3d> points, const RobustOptions& options) {
  SH_TRY(ValidateRobustOptions(options));
  const std::size_t n = points.size();
  if (n < 3) return Status::Error(Code::kInvalidArgument, "plane fit: %zu points, need at least 3", n);
  for (std::size_t i = 0; i < n; ++i)
    if (!points[i].allFinite())
      return Status::Error(Code::kInvalidArgument, "plane fit: point %zu is not finite", i);
  PlaneFit fit;
  double threshold = std::numeric_limits<double>::infinity();
  for (int round = 0; round <= options.refits; ++round) {
    // Two passes (centroid, then covariance about it) keep the precision at robot-frame offsets.
    Eigen::Vector3d c = Eigen::Vector3d::Zero();
    int m = 0;
    for (const Eigen::Vector3d& p : points) {
      if (round > 0 && std::fabs(fit.Distance(p)) > threshold) continue;
      c += p;
      ++m;
    }
    if (m < 3)
      return Status::Error(Code::kInvalidArgument, "plane fit: %d of %zu points within %.3f mm, need 3", m, n,
                           threshold);
    c /= m;
    Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
    for (const Eigen::Vector3d& p : points) {
      if (round > 0 && std::fabs(fit.Distance(p)) > threshold) continue;
      const Eigen::Vector3d q = p - c;
      cov.noalias() += q * q.transpose();
    }
    cov /= m;
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(cov);
    const Eigen::Vector3d ev = es.eigenvalues().cwiseMax(0.0);  // ascending
    if (!(ev(2) > 0.0) || std::sqrt(ev(1)) < 1e-6 * std::sqrt(ev(2)) + 1e-9)
      return Status::Error(Code::kInvalidArgument,
                           "plane fit: the %d points are %s (spread across their line %.2g mm)", m,
                           ev(2) > 0.0 ? "collinear" : "one point", std::sqrt(ev(1)));
    Eigen::Vector3d normal = es.eigenvectors().col(0).normalized();
    int k = 0;
    normal.cwiseAbs().maxCoeff(&k);
    if (normal(k) < 0) normal = -normal;
    fit.normal = normal;
    fit.point_mm = c;
    fit.rms_mm = std::sqrt(ev(0));
    fit.inliers = m;
    fit.threshold_mm = threshold;
    threshold = NextThreshold(options, fit.rms_mm);
  }
  if (!fit.normal.allFinite() || !std::isfinite(fit.rms_mm))
    return Status::Error(Code::kInternal, "plane fit: non-finite result");
  return fit;
}

}  // namespace seamhead
