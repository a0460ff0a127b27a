#include "hal/sim/rig.h"

#include <Eigen/Cholesky>
#include <Eigen/LU>
#include <cmath>

namespace seamhead::sim {

Eigen::Vector2d TrueLens::Distort(const Eigen::Vector2d& xn) const {
  const Eigen::Vector2d d = model.Distort(xn);
  if (!extra.any()) return d;
  const double x = xn.x(), y = xn.y();
  const double r2 = x * x + y * y, r4 = r2 * r2, r8 = r4 * r4;
  return {d.x() + x * extra.k4 * r8 + extra.s1 * r2 + extra.s2 * r4,
          d.y() + y * extra.k4 * r8 + extra.s3 * r2 + extra.s4 * r4};
}

Eigen::Vector2d TrueLens::Project(const Eigen::Vector3d& p) const {
  if (!extra.any()) return model.Project(p);
  const Eigen::Vector2d d = Distort({p.x() / p.z(), p.y() / p.z()});
  return {model.fx * d.x() + model.cx, model.fy * d.y() + model.cy};
}

Eigen::Vector3d TrueLens::Ray(const Eigen::Vector2d& pixel) const {
  if (!extra.any()) return model.Ray(pixel);
  const Eigen::Vector2d xd((pixel.x() - model.cx) / model.fx, (pixel.y() - model.cy) / model.fy);
  const Eigen::Vector2d x = InvertDistortion([this](const Eigen::Vector2d& v) { return Distort(v); }, xd);
  return {x.x(), x.y(), 1.0};
}

CameraModel FitBrownModel(const TrueLens& lens, double* rms_px) {
  if (rms_px) *rms_px = 0;
  if (!lens.extra.any()) return lens.model;
  const CameraModel& m = lens.model;
  // Distort_5(x) - x is linear in (k1, k2, p1, p2, k3): accumulate the normal
  // equations of the pixel residuals (x rows scaled by fx, y rows by fy).
  constexpr int kStep = 8;
  const auto rows = [&](const Eigen::Vector2d& xn, Eigen::Matrix<double, 5, 1>* ax,
                        Eigen::Matrix<double, 5, 1>* ay) {
    const double x = xn.x(), y = xn.y(), r2 = x * x + y * y;
    *ax << x * r2, x * r2 * r2, 2 * x * y, r2 + 2 * x * x, x * r2 * r2 * r2;
    *ay << y * r2, y * r2 * r2, r2 + 2 * y * y, 2 * x * y, y * r2 * r2 * r2;
    *ax *= m.fx;
    *ay *= m.fy;
  };
  Eigen::Matrix<double, 5, 5> ata = Eigen::Matrix<double, 5, 5>::Zero();
  Eigen::Matrix<double, 5, 1> atb = Eigen::Matrix<double, 5, 1>::Zero();
  for (int py = 0; py < m.height; py += kStep)
    for (int px = 0; px < m.width; px += kStep) {
      const Eigen::Vector3d ray = lens.Ray({double(px), double(py)});
      const Eigen::Vector2d xn(ray.x(), ray.y());
      Eigen::Matrix<double, 5, 1> ax, ay;
      rows(xn, &ax, &ay);
      // Target: the true pixel minus the undistorted pinhole projection.
      const double bx = px - (m.fx * xn.x() + m.cx), by = py - (m.fy * xn.y() + m.cy);
      ata += ax * ax.transpose() + ay * ay.transpose();
      atb += ax * bx + ay * by;
    }
  const Eigen::Matrix<double, 5, 1> k = ata.ldlt().solve(atb);
  CameraModel fit = m;
  fit.k1 = k[0];
  fit.k2 = k[1];
  fit.p1 = k[2];
  fit.p2 = k[3];
  fit.k3 = k[4];
  if (rms_px) {
    double sum = 0;
    int n = 0;
    for (int py = 0; py < m.height; py += kStep)
      for (int px = 0; px < m.width; px += kStep, ++n)
        sum += (fit.Project(lens.Ray({double(px), double(py)})) - Eigen::Vector2d(px, py)).squaredNorm();
    *rms_px = std::sqrt(sum / n);
  }
  return fit;
}

StereoCalibration TrueCalibration(const RigConfig& rig) {
  StereoCalibration c;
  c.width = rig.left.width;
  c.height = rig.left.height;
  c.left = FitBrownModel(rig.lens(0));
  c.right = FitBrownModel(rig.lens(1));
  const Eigen::Isometry3d right_from_left = rig.head_from_right.inverse() * rig.head_from_left;
  c.R = right_from_left.linear();
  c.T = right_from_left.translation();
  c.robot_from_cam = (rig.robot_from_head * rig.head_from_left).matrix();
  return c;
}

}  // namespace seamhead::sim
