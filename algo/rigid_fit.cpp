#include "algo/rigid_fit.h"

#include <Eigen/Dense>
#include <Eigen/SVD>
#include <cmath>

namespace seamhead {

Result<RigidFit> FitRigid(std::span<const Eigen::Vector3d> from, std::span<const Eigen::Vector3d> to,
                          double min_separation_mm) {
  const std::size_t n = from.size();
  if (n != to.size())
    return Status::Error(Code::kInvalidArgument, "rigid fit: %zu source points but %zu target points", n,
                         to.size());
  if (n < 3) return Status::Error(Code::kInvalidArgument, "rigid fit: %zu points, need at least 3", n);
  for (std::size_t i = 0; i < n; ++i)
    for (std::size_t j = i + 1; j < n; ++j) {
      if ((from[i] - from[j]).norm() < min_separation_mm)
        return Status::Error(Code::kInvalidArgument,
                             "points %zu and %zu are the same point in the camera frame (%.3f mm apart)",
                             i + 1, j + 1, (from[i] - from[j]).norm());
      if ((to[i] - to[j]).norm() < min_separation_mm)
        return Status::Error(Code::kInvalidArgument,
                             "points %zu and %zu are the same point in the robot frame (%.3f mm apart)",
                             i + 1, j + 1, (to[i] - to[j]).norm());
    }
  Eigen::Vector3d ca = Eigen::Vector3d::Zero(), cb = Eigen::Vector3d::Zero();
  for (std::size_t i = 0; i < n; ++i) {
    ca += from[i];
    cb += to[i];
  }
  ca /= static_cast<double>(n);
  cb /= static_cast<double>(n);
  Eigen::Matrix3d H = Eigen::Matrix3d::Zero(), S = Eigen::Matrix3d::Zero();
  for (std::size_t i = 0; i < n; ++i) {
    H += (from[i] - ca) * (to[i] - cb).transpose();
    S += (from[i] - ca) * (from[i] - ca).transpose();
  }
  // Collinear sets leave the rotation about their line undetermined.
  const Eigen::JacobiSVD<Eigen::Matrix3d> spread(S);
  const Eigen::Vector3d sv = spread.singularValues();
  if (sv(1) < 1e-6 * sv(0) || std::sqrt(sv(1) / n) < 0.5)
    return Status::Error(
        Code::kInvalidArgument,
        "the %zu points are (nearly) collinear: spread across the line %.3f mm; use points that span "
        "a plane or a volume",
        n, std::sqrt(sv(1) / n));
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(H, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d D = Eigen::Matrix3d::Identity();
  if ((svd.matrixV() * svd.matrixU().transpose()).determinant() < 0) D(2, 2) = -1;  // no reflection
  RigidFit fit;
  fit.transform.linear() = svd.matrixV() * D * svd.matrixU().transpose();
  fit.transform.translation() = cb - fit.transform.linear() * ca;
  double s2 = 0;
  for (std::size_t i = 0; i < n; ++i) s2 += (to[i] - fit.transform * from[i]).squaredNorm();
  fit.rms_mm = std::sqrt(s2 / n);
  return fit;
}

}  // namespace seamhead
