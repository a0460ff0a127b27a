// Offset of a measured seam from a taught one: the rigid transform T with measured ≈ T * taught, by ICP
// (Besl & McKay 1992) between the two seams sampled along arc length (e.g. ResampleByArcLength at 1 mm):
// each measured point is paired with its nearest point on the taught polyline (point to segment, so the
// sampling does not quantise the pairs); pairs whose nearest point is a taught end point (the measured
// seam runs beyond the taught one), farther than max_pair_mm, or (after the first round) beyond
// trim_sigmas rms are left out; T by SVD (algo/rigid_fit.h) until the pairs settle, then by Gauss-Newton
// on the distances to the taught tangent lines (point to line, Chen & Medioni 1992, which does not creep
// along the seam), until no point moves more than tolerance_mm. Starts from the identity: the offset must be
// small against the seam's bends (a few mm and degrees, what fit-up changes). A straight seam leaves the
// rotation about itself and the shift along itself undetermined: then the smallest rotation turning the
// taught direction into the measured one and the centroid shift are reported, with straight = true. Robot
// frame, mm, degrees. Configure() allocates; Estimate() does not.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <memory>
#include <span>

#include "algo/core/status.h"

namespace seamhead {

struct SeamOffsetConfig {
  int max_iterations = 100;    // [1, 1000]
  double tolerance_mm = 1e-5;  // (0, 1]
  double max_pair_mm = 10;     // > 0
  double trim_sigmas = 3;      // >= 1
  int min_pairs = 5;           // >= 3
};

Status ValidateSeamOffsetConfig(const SeamOffsetConfig& config);

struct SeamOffset {
  Eigen::Isometry3d transform = Eigen::Isometry3d::Identity();  // measured = transform * taught
  Eigen::Vector3d translation_mm = Eigen::Vector3d::Zero();     // transform.translation()
  double rotation_deg = 0;                                      // angle of transform.linear()
  Eigen::Vector3d rotation_axis = Eigen::Vector3d::UnitZ();     // unit (any when the angle is 0)
  double max_deviation_mm = 0;  // largest distance of a paired measured point to the moved taught seam
  double rms_mm = 0;            // of the pairs
  double max_offset_mm = 0;     // largest distance of a measured point to the taught seam before the fit
  int pairs = 0, iterations = 0;
  bool straight = false;  // see above
};

class SeamOffsetEstimator {
 public:
  Status Configure(int max_points);
  // Both ordered along the seam, at least config.min_pairs points each, finite.
  Result<SeamOffset> Estimate(std::span<const Eigen::Vector3d> taught,
                              std::span<const Eigen::Vector3d> measured, const SeamOffsetConfig& config = {});

 private:
  int capacity_ = 0;
  std::unique_ptr<Eigen::Vector3d[]> from_, to_, dir_;
  std::unique_ptr<int[]> hint_;
};

}  // namespace seamhead
