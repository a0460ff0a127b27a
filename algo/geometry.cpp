#include "algo/geometry.h"

#include <cmath>
#include <cstdio>

namespace seamhead {

bool IsRotation(const Eigen::Matrix3d& R, double tolerance) {
  if (!R.allFinite()) return false;
  return (R * R.transpose() - Eigen::Matrix3d::Identity()).norm() <= tolerance && R.determinant() > 0;
}

bool IsRigid(const Eigen::Matrix4d& T, double tolerance) {
  return T.allFinite() && IsRotation(T.topLeftCorner<3, 3>(), tolerance) && T(3, 0) == 0 && T(3, 1) == 0 &&
         T(3, 2) == 0 && T(3, 3) == 1;
}

Eigen::Matrix3d RotationFromRpyDeg(double rx, double ry, double rz) {
  const double k = M_PI / 180.0;
  return (Eigen::AngleAxisd(rz * k, Eigen::Vector3d::UnitZ()) * Eigen::AngleAxisd(ry * k, Eigen::Vector3d::UnitY()) *
          Eigen::AngleAxisd(rx * k, Eigen::Vector3d::UnitX()))
      .toRotationMatrix();
}

Result<Eigen::Matrix3d> RotationFromQuaternion(double w, double x, double y, double z) {
  const Eigen::Quaterniond q(w, x, y, z);
  if (!std::isfinite(q.norm()) || std::abs(q.norm() - 1.0) > 1e-3)
    return Status::Error(Code::kInvalidArgument, "quaternion norm %.6f is not 1 (within 1e-3)", q.norm());
  return q.normalized().toRotationMatrix();
}

Result<Eigen::Isometry3d> ParseFlangePose(const char* text) {
  double v[7];
  char tail = 0;
  if (std::sscanf(text, "%lf,%lf,%lf,%lf,%lf,%lf,%lf%c", &v[0], &v[1], &v[2], &v[3], &v[4], &v[5], &v[6],
                  &tail) != 7)
    return Status::Error(Code::kInvalidArgument, "flange pose '%s': expected x,y,z,qw,qx,qy,qz (mm, unit quaternion)",
                         text);
  for (double d : v)
    if (!std::isfinite(d)) return Status::Error(Code::kInvalidArgument, "flange pose '%s': not finite", text);
  Result<Eigen::Matrix3d> R = RotationFromQuaternion(v[3], v[4], v[5], v[6]);
  if (!R.ok()) return R.status().WithContext("flange pose '%s': ", text);
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = *R;
  T.translation() = Eigen::Vector3d(v[0], v[1], v[2]);
  return T;
}

Status ApplyFlangePose(const Eigen::Isometry3d& base_from_flange, StereoCalibration* calib) {
  if (!calib->has_flange_from_cam)
    return Status::Error(Code::kFailedPrecondition,
                         "calibration has no T_flange_cam: run seamhead handeye first");
  calib->robot_from_cam = base_from_flange.matrix() * calib->flange_from_cam;
  return Status::Ok();
}

}  // namespace seamhead
