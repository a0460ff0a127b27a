// Disparity -> 3-D points: X = Q * [x y d 1]^T in the rectified left camera
// frame (OpenCV's reprojection matrix), then into the output frame with a
// rigid transform (e.g. robot_from_cam * R1^T). Units follow Q (mm).
#pragma once

#include <Eigen/Core>
#include <cstdint>

#include "algo/core/image.h"
#include "algo/core/status.h"

namespace seamhead {

struct PointBuffer {
  float* xyz = nullptr;           // 3 floats per point
  std::uint8_t* gray = nullptr;   // intensity per point (may be null)
  std::int32_t* pixel = nullptr;  // y * width + x of the source pixel (may be null)
  int capacity = 0;
  int count = 0;
};

// Fills `out` with one point per valid disparity; intensity from `gray`
// (rectified left, may be empty). kResourceExhausted if capacity is short.
Status DisparityToPoints(ImageView<const float> disparity, Gray8 gray, const Eigen::Matrix4d& Q,
                         const Eigen::Matrix4d& out_from_rect, PointBuffer* out);

}  // namespace seamhead
