// Speckle removal on a disparity map: 4-connected regions whose neighbouring
// disparities differ by at most max_step px are labelled; regions smaller
// than min_region px are invalidated (isolated mismatches next to
// saturated or shadowed areas). Same idea as cv::filterSpeckles.
#pragma once

#include <cstdint>
#include <memory>

#include "algo/core/image.h"
#include "algo/core/status.h"

namespace seamhead {

class SpeckleFilter {
 public:
  Status Configure(int width, int height);  // allocates label and queue buffers
  // Returns the number of pixels invalidated through *removed. No allocation.
  Status Apply(ImageView<float> disparity, int min_region, float max_step, int* removed);

 private:
  int width_ = 0, height_ = 0;
  std::unique_ptr<std::int32_t[]> label_, queue_;
};

}  // namespace seamhead
