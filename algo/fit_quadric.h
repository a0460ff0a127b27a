// General quadric fit, f(p) = q0 x^2 + q1 y^2 + q2 z^2 + q3 xy + q4 xz + q5 yz + q6 x + q7 y + q8 z + q9
// = 0 (robot frame, mm), by Taubin's method (Taubin 1991, PAMI 13(11)): minimise sum f^2 / sum |grad f|^2,
// i.e. the smallest generalized eigenvector of the 10x10 scatter M of the monomials against their
// gradients' scatter N, after centring and scaling the points, with a small ridge on N (regularised
// least squares). Trimmed refits (algo/fit_robust.h) on the Sampson distance |f| / |grad f|. The
// coefficients are returned as a unit vector whose largest-magnitude entry is positive.
// Fixed-size Eigen only, no allocation.
#pragma once

#include <Eigen/Core>
#include <span>

#include "algo/core/status.h"
#include "algo/fit_robust.h"

namespace seamhead {

struct QuadricOptions {
  RobustOptions robust;
  double ridge = 1e-9;  // relative to trace(N) / 9
};

struct QuadricFit {
  double q[10] = {};        // unit coefficient vector, robot frame, mm
  double rms_mm = 0;        // Sampson distance rms of the inliers
  double threshold_mm = 0;  // inlier threshold of the last round
  int inliers = 0;
  Eigen::Vector3d centroid_mm = Eigen::Vector3d::Zero();
  // |second-smallest| / |largest| eigenvalue of the 4x4 matrix [A b/2; b^T/2 c] in the fit's centred,
  // scaled frame: ~0 for a pair of planes (rank 2), clearly > 0 for cylinders, cones, ellipsoids, saddles.
  double rank_margin = 0;

  double Value(const Eigen::Vector3d& p) const;
  Eigen::Vector3d Gradient(const Eigen::Vector3d& p) const;
  double SampsonDistance(const Eigen::Vector3d& p) const;  // |f| / |grad f|, mm
};

// kInvalidArgument: fewer than 9 points, a non-finite coordinate, points that do not determine one
// quadric (planar, collinear, coincident: a second, different quadric fits them as well).
Result<QuadricFit> FitQuadric(std::span<const Eigen::Vector3d> points, const QuadricOptions& options = {});

}  // namespace seamhead
