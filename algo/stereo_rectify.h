// Epipolar rectification (R1 R2 P1 P2 Q) of a calibrated stereo pair without OpenCV: Bouguet's method
// as OpenCV 4.6's cv::stereoRectify computes it with flags = 0 (principal points not forced equal, only
// their y averaged, so verged rigs keep their common field of view) and newImageSize = imageSize.
#pragma once

#include "algo/calibration.h"
#include "algo/core/status.h"

namespace seamhead {

// alpha in [0, 1]: 0 = the rectified images show only valid pixels, 1 = they keep every source pixel,
// in between interpolates the scale; negative = no scaling (OpenCV's -1). Horizontal rigs only:
// refuses a baseline of 1 mm or less and vertically stacked cameras.
Result<Rectification> ComputeRectification(const StereoCalibration& calib, double alpha);

}  // namespace seamhead
