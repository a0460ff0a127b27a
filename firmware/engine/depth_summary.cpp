#include "firmware/engine/depth_summary.h"

#include <cmath>
#include <limits>

#include "algo/sssd.h"

namespace seamhead::fw {

DepthSummary SummarizeDepth(ImageView<const float> disparity, const Eigen::Matrix4d& Q) {
  DepthSummary s;
  if (disparity.empty()) return s;
  // Q maps (x, y, d, 1) to homogeneous 3-D in the rectified left frame: Z = Q(2,3) / (Q(3,2) d + Q(3,3)).
  double lo = std::numeric_limits<double>::infinity(), hi = -lo, sum = 0;
  long n = 0;
  for (int y = 0; y < disparity.height; ++y) {
    const float* row = disparity.row(y);
    for (int x = 0; x < disparity.width; ++x) {
      const float d = row[x];
      if (!IsValidDisparity(d)) continue;
      const double w = Q(3, 2) * d + Q(3, 3);
      if (!(std::abs(w) > 1e-12)) continue;
      const double z = std::abs(Q(2, 3) / w);
      lo = std::min(lo, z);
      hi = std::max(hi, z);
      sum += z;
      ++n;
    }
  }
  s.valid = static_cast<int>(n);
  s.valid_fraction = static_cast<double>(n) / (static_cast<double>(disparity.width) * disparity.height);
  if (n > 0) {
    s.min_mm = lo;
    s.max_mm = hi;
    s.mean_mm = sum / static_cast<double>(n);
  }
  return s;
}

}  // namespace seamhead::fw
