// Rigid transform between two point sets by SVD (Kabsch / Umeyama without
// scale, Arun et al. 1987): finds T minimising sum |to_i - T from_i|^2.
// Eggert, Lorusso & Fisher 1997 compare it with the other closed forms.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <span>

#include "algo/core/status.h"

namespace seamhead {

struct RigidFit {
  Eigen::Isometry3d transform = Eigen::Isometry3d::Identity();  // to = transform * from
  double rms_mm = 0;
};

// kInvalidArgument for fewer than 3 points, sizes that differ, duplicated
// points (closer than min_separation_mm) or collinear points; the message
// names the offending indices.
Result<RigidFit> FitRigid(std::span<const Eigen::Vector3d> from, std::span<const Eigen::Vector3d> to,
                          double min_separation_mm = 0.5);

}  // namespace seamhead
