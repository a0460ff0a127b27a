// The test oracle for seamhead's matcher: a plain, textbook spacetime stereo
// matcher in float, written to be obviously correct rather than fast or good.
//   1. rectification by OpenCV (initUndistortRectifyMap + remap, bilinear), to
//      the same rectified geometry seamhead uses;
//   2. per pixel, the temporal sequence minus its temporal mean;
//   3. zero-mean normalized cross-correlation over a 3x3 window and all frames,
//      for every disparity of the search range;
//   4. integer winner-take-all, then a parabola through the three correlations
//      around the maximum;
//   5. a pixel is kept when its best correlation is >= 0.5 and the right
//      image's own winner at x - d is within 1 px of d. Nothing else: no
//      smoothing, no unlit or saturation test, no speckle filter.
#pragma once

#include <opencv2/core.hpp>
#include <vector>

#include "algo/calibration.h"
#include "algo/core/image.h"

namespace seamhead::test {

struct OracleConfig {
  int min_disparity = 0, num_disparities = 128;  // the search range, as seamhead's
  int window_radius = 1;                         // 3x3
  double min_correlation = 0.5;
  int lr_tolerance_px = 1;
};

// Raw (unrectified) 8-bit pattern frames of both cameras, in the same order.
// The result: disparity per rectified left pixel, kInvalidDisparity where none.
Image<float> OracleMatch(const std::vector<cv::Mat>& left_raw, const std::vector<cv::Mat>& right_raw,
                         const StereoCalibration& calib, const Rectification& rect, const OracleConfig& config);

}  // namespace seamhead::test
