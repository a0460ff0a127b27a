#include "algo/camera_model.h"

#include <Eigen/LU>
#include <cmath>

namespace seamhead {

Eigen::Matrix3d CameraModel::K() const {
  Eigen::Matrix3d k;
  k << fx, 0, cx, 0, fy, cy, 0, 0, 1;
  return k;
}

Eigen::Vector2d CameraModel::Distort(const Eigen::Vector2d& xn) const {
  const double x = xn.x(), y = xn.y();
  const double r2 = x * x + y * y;
  const double radial = 1 + r2 * (k1 + r2 * (k2 + r2 * k3));
  return {x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x),
          y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y};
}

Eigen::Vector2d CameraModel::Undistort(const Eigen::Vector2d& xd) const {
  return InvertDistortion([this](const Eigen::Vector2d& x) { return Distort(x); }, xd);
}

Eigen::Vector2d CameraModel::UndistortFixedPoint(const Eigen::Vector2d& xd, int iterations) const {
  // The operation order follows OpenCV's so that results agree to the last bit.
  double x = xd.x(), y = xd.y();
  for (int i = 0; i < iterations; ++i) {
    const double r2 = x * x + y * y;
    const double inv_radial = 1 / (1 + ((k3 * r2 + k2) * r2 + k1) * r2);
    if (inv_radial < 0) return xd;
    const double dx = 2 * p1 * x * y + p2 * (r2 + 2 * x * x);
    const double dy = p1 * (r2 + 2 * y * y) + 2 * p2 * x * y;
    x = (xd.x() - dx) * inv_radial;
    y = (xd.y() - dy) * inv_radial;
  }
  return {x, y};
}

Eigen::Vector2d CameraModel::Project(const Eigen::Vector3d& p) const {
  const Eigen::Vector2d d = Distort({p.x() / p.z(), p.y() / p.z()});
  return {fx * d.x() + cx, fy * d.y() + cy};
}

Eigen::Vector3d CameraModel::Ray(const Eigen::Vector2d& pixel) const {
  const Eigen::Vector2d u = Undistort({(pixel.x() - cx) / fx, (pixel.y() - cy) / fy});
  return {u.x(), u.y(), 1.0};
}

}  // namespace seamhead
