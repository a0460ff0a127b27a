// Plane fit by total least squares: the normal is the eigenvector of the points' covariance with the
// smallest eigenvalue (Pearson 1901), the plane passes through their centroid; trimmed refits
// (algo/fit_robust.h) on the orthogonal distance. Units: mm. The normal's sign: its largest
// component is positive (callers orient it toward a viewpoint). Fixed-size Eigen only, no allocation.
#pragma once

#include <Eigen/Core>
#include <span>

#include "algo/core/status.h"
#include "algo/fit_robust.h"

namespace seamhead {

struct PlaneFit {
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();   // unit
  Eigen::Vector3d point_mm = Eigen::Vector3d::Zero();  // centroid of the inliers
  double rms_mm = 0;                                   // orthogonal distance rms of the inliers
  double threshold_mm = 0;  // inlier threshold of the last round (infinite if no refit)
  int inliers = 0;
  double Distance(const Eigen::Vector3d& p) const { return normal.dot(p - point_mm); }
};

// kInvalidArgument: fewer than 3 points, a non-finite coordinate, coincident or collinear points,
// fewer than 3 inliers left after trimming.
Result<PlaneFit> FitPlane(std::span<const Eigen::Vector3d> points, const RobustOptions& options = {});

}  // namespace seamhead
