// The depth summary of a scan: nearest, farthest and mean depth of the valid disparities (distance along
// the rectified left camera's optical axis, mm) and the share of pixels that have one. Published to the
// controller and in result.json ("depth"). No allocation.
#pragma once

#include "algo/core/image.h"
#include <Eigen/Core>

namespace seamhead::fw {

struct DepthSummary {
  double min_mm = 0, max_mm = 0, mean_mm = 0;  // 0 when no pixel is valid
  double valid_fraction = 0;                    // [0, 1]
  int valid = 0;
};

DepthSummary SummarizeDepth(ImageView<const float> disparity, const Eigen::Matrix4d& Q);

}  // namespace seamhead::fw
