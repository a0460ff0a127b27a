// Trimmed refits shared by the surface fits: fit on all points, then `refits` times on the points
// whose residual is within max(trim_sigmas * rms, min_threshold_mm) of the previous fit, rms being
// that of the previous fit's inliers (a hard-redescending M-estimator; a few % gross outliers go in
// the first round, the threshold then settles near trim_sigmas * sigma).
#pragma once

#include <algorithm>

#include "algo/core/status.h"

namespace seamhead {

struct RobustOptions {
  int refits = 3;                  // [0, 20]
  double trim_sigmas = 3.0;        // [1.5, 10]
  double min_threshold_mm = 0.02;  // the threshold never drops below this
};

inline Status ValidateRobustOptions(const RobustOptions& o) {
  if (o.refits < 0 || o.refits > 20)
    return Status::Error(Code::kOutOfRange, "fit: refits %d outside [0, 20]", o.refits);
  if (!(o.trim_sigmas >= 1.5 && o.trim_sigmas <= 10))
    return Status::Error(Code::kOutOfRange, "fit: trim_sigmas %g outside [1.5, 10]", o.trim_sigmas);
  if (!(o.min_threshold_mm > 0 && o.min_threshold_mm < 1e3))
    return Status::Error(Code::kOutOfRange, "fit: min_threshold_mm %g outside (0, 1000)", o.min_threshold_mm);
  return Status::Ok();
}

inline double NextThreshold(const RobustOptions& o, double rms_mm) {
  return std::max(o.trim_sigmas * rms_mm, o.min_threshold_mm);
}

}  // namespace seamhead
