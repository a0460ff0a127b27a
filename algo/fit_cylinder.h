// Cylinder fit. Initial axis from the surface normals: the eigenvector of sum n n^T with the smallest
// eigenvalue (normals of a cylinder lie on the great circle orthogonal to its axis); initial axis
// point and radius from an algebraic circle fit (Kasa 1976) of the points projected along it; then
// Levenberg–Marquardt (Marquardt 1963) on the geometric residual e = |(p - a) x d| - r over
// (d: 2 rotation angles, a: 2 offsets orthogonal to d, r), r kept above min_radius_mm, with trimmed
// refits (algo/fit_robust.h: truncated quadratic loss). A patch that is (nearly) flat — normals
// spanning less than min_arc_deg, a radius above max_radius_mm, or points bulging out of their chord
// plane by less than min_sagitta_sigmas rms — is a failure, never a huge cylinder. Units: mm.
// axis_dir's largest component is positive. Fixed-size Eigen only, no allocation.
#pragma once

#include <Eigen/Core>
#include <span>

#include "algo/core/status.h"
#include "algo/fit_robust.h"

namespace seamhead {

struct CylinderOptions {
  RobustOptions robust;
  int max_iterations = 50;  // LM iterations per round, [1, 500]
  double min_arc_deg = 10;  // the normals must span at least this arc
  double min_radius_mm = 0.5;
  double max_radius_mm = 2000;
  double min_sagitta_sigmas = 3;  // sagitta of the points' arc vs the fit rms
};

struct CylinderFit {
  Eigen::Vector3d axis_dir = Eigen::Vector3d::UnitZ();      // unit
  Eigen::Vector3d axis_point_mm = Eigen::Vector3d::Zero();  // on the axis, middle of the points' extent
  double radius_mm = 0;
  double length_mm = 0;     // extent of the inliers along the axis
  double rms_mm = 0;        // geometric residual rms of the inliers
  double threshold_mm = 0;  // inlier threshold of the last round
  double arc_deg = 0;       // angle the inliers subtend around the axis (360 for a full ring)
  int inliers = 0;
  int iterations = 0;                               // LM iterations, all rounds
  double Distance(const Eigen::Vector3d& p) const;  // signed: outside > 0
};

// points: the surface points; normals: unit surface normals of (some of) them, any sign (only the
// initial axis uses them; their count may differ from the points'). kInvalidArgument on degenerate
// input (too few points or normals, non-finite values, a flat patch, a collinear set).
Result<CylinderFit> FitCylinder(std::span<const Eigen::Vector3d> points,
                                std::span<const Eigen::Vector3d> normals,
                                const CylinderOptions& options = {});

// The same refinement and checks from a given cylinder (e.g. the segmentation's), no normals needed.
Result<CylinderFit> RefineCylinder(std::span<const Eigen::Vector3d> points, const CylinderFit& initial,
                                   const CylinderOptions& options = {});

}  // namespace seamhead
