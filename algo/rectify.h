// Epipolar rectification by a precomputed fixed-point lookup table.
//
// ComputeRectifyMap gives, for every rectified pixel, the source position in
// the raw (distorted) image, like cv::initUndistortRectifyMap. RemapTable
// turns such a float map into 5-bit subpixel fractions with 15-bit bilinear
// weights once at configure time; Apply() then remaps one 8-bit frame with
// integer arithmetic only (border: constant 0) and allocates nothing.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <memory>

#include "algo/camera_model.h"
#include "algo/core/image.h"
#include "algo/core/status.h"

namespace seamhead {

// R: rectifying rotation (raw camera -> rectified camera), P: 3x3 left block
// of the rectified projection matrix. Writes map_x/map_y (px in raw image).
void ComputeRectifyMap(const CameraModel& camera, const Eigen::Matrix3d& R, const Eigen::Matrix3d& P,
                       ImageView<float> map_x, ImageView<float> map_y);

class RemapTable {
 public:
  static constexpr int kFractionBits = 5;                // as OpenCV's INTER_BITS
  static constexpr int kFractions = 1 << kFractionBits;  // 32 steps per pixel
  static constexpr int kWeightBits = 15;                 // weights sum to 2^15

  // Configure time: allocates the table. The maps are rectified-sized; the
  // source image is src_width x src_height.
  Status Build(ImageView<const float> map_x, ImageView<const float> map_y, int src_width, int src_height);

  // Remaps src (src_width x src_height) into dst (map-sized). No allocation.
  Status Apply(Gray8 src, MutableGray8 dst) const;

  int width() const { return width_; }
  int height() const { return height_; }
  // True where the rectified pixel samples at least one source pixel.
  bool Covered(int x, int y) const;

 private:
  struct Entry {
    std::int32_t x0;     // integer source column of the top-left tap
    std::int32_t y0;     // integer source row
    std::uint16_t frac;  // (fy << 5) | fx
    std::uint8_t mode;   // 0: all taps inside, 1: some taps outside, 2: none inside
    std::uint8_t pad;
  };
  std::unique_ptr<Entry[]> entries_;
  std::int32_t weights_[kFractions * kFractions][4] = {};
  int width_ = 0, height_ = 0, src_width_ = 0, src_height_ = 0;
};

}  // namespace seamhead
