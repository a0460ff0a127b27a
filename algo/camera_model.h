// Pinhole camera with Brown–Conrady distortion, OpenCV's 5-coefficient
// convention (k1 k2 p1 p2 k3). Units: pixels for image coordinates,
// normalized (x/z, y/z) for ray coordinates.
#pragma once

#include <Eigen/Core>
#include <Eigen/LU>

namespace seamhead {

struct CameraModel {
  double fx = 0, fy = 0, cx = 0, cy = 0;
  double k1 = 0, k2 = 0, p1 = 0, p2 = 0, k3 = 0;
  int width = 0, height = 0;

  Eigen::Matrix3d K() const;
  // Ideal normalized coordinates -> distorted normalized coordinates.
  Eigen::Vector2d Distort(const Eigen::Vector2d& xn) const;
  // Distorted normalized -> ideal normalized (iterative; |residual| < 1e-12).
  Eigen::Vector2d Undistort(const Eigen::Vector2d& xd) const;
  // Distorted normalized -> ideal normalized by exactly `iterations` fixed-point steps
  // x <- (xd - tangential(x)) / radial(x), OpenCV's undistortPoints (5 steps there); returns xd if the
  // radial factor turns negative. Coarser than Undistort for strong distortion; for agreement with OpenCV.
  Eigen::Vector2d UndistortFixedPoint(const Eigen::Vector2d& xd, int iterations) const;
  // Camera-frame point (mm) -> distorted pixel. z must be > 0.
  Eigen::Vector2d Project(const Eigen::Vector3d& p) const;
  // Distorted pixel -> unit-z ray (x, y, 1) in the camera frame.
  Eigen::Vector3d Ray(const Eigen::Vector2d& pixel) const;
};

// Inverts a distortion (ideal normalized -> distorted normalized) at xd by
// Newton's method with a numeric Jacobian, starting from xd; converges in a
// few steps for lenses whose distortion is monotonic over the image (all
// real machine-vision lenses). |residual| < 1e-13.
template <class Distortion>
Eigen::Vector2d InvertDistortion(const Distortion& distort, const Eigen::Vector2d& xd) {
  Eigen::Vector2d x = xd;
  for (int i = 0; i < 20; ++i) {
    const Eigen::Vector2d f = distort(x) - xd;
    if (f.squaredNorm() < 1e-26) break;
    const double h = 1e-7;
    Eigen::Matrix2d J;
    J.col(0) = (distort(x + Eigen::Vector2d(h, 0)) - distort(x - Eigen::Vector2d(h, 0))) / (2 * h);
    J.col(1) = (distort(x + Eigen::Vector2d(0, h)) - distort(x - Eigen::Vector2d(0, h))) / (2 * h);
    x -= J.inverse() * f;
  }
  return x;
}

}  // namespace seamhead
