// Rectifying rotations and projections (R1 R2 P1 P2 Q) from a stereo
// calibration, computed once at start-up with cv::stereoRectify. Principal
// points are not forced equal (no CALIB_ZERO_DISPARITY), so verged rigs keep
// their common field of view; disparities may then be negative.
#pragma once

#include "algo/calibration.h"
#include "algo/core/status.h"

namespace seamhead::fw {

Result<Rectification> ComputeRectification(const StereoCalibration& calib, double alpha);

}  // namespace seamhead::fw
