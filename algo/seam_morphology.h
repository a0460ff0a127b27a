// Gray-scale morphology on 8-bit images with a rectangular structuring element (a line is a rectangle one
// pixel thick): dilation (max), erosion (min), closing (erosion of the dilation) and the bottom-hat
// ("black-hat": closing minus image, Meyer 1979 / Soille 2003 §4.4) that turns a dark feature narrower
// than the element into a bright ridge on a near-zero background. Conventions are OpenCV's
// (cv::morphologyEx with its default border): element offsets [-anchor, size-1-anchor] with anchor
// size/2, the same offsets for dilation and erosion, pixels outside the image never win, the
// difference saturates at 0. Separable row and column passes, O(size) vectorised per pixel.
// Configure() allocates; the calls do not.
#pragma once

#include <cstdint>
#include <memory>

#include "algo/core/image.h"
#include "algo/core/status.h"

namespace seamhead {

struct StructuringElement {
  int width = 15;   // px along rows, [1, 255]; 1 = a vertical line
  int height = 15;  // px along columns, [1, 255]; 1 = a horizontal line
};

Status ValidateStructuringElement(const StructuringElement& se);

class Morphology {
 public:
  // Buffers for images up to width x height.
  Status Configure(int width, int height);
  // dst may not alias src; all views the same size, at most the configured one.
  Status Dilate(Gray8 src, const StructuringElement& se, MutableGray8 dst);
  Status Erode(Gray8 src, const StructuringElement& se, MutableGray8 dst);
  Status Close(Gray8 src, const StructuringElement& se, MutableGray8 dst);
  // dst = saturate(Close(src) - src).
  Status BottomHat(Gray8 src, const StructuringElement& se, MutableGray8 dst);

 private:
  Status Check(Gray8 src, const StructuringElement& se, MutableGray8 dst) const;
  template <bool kMax>
  void Apply(Gray8 src, const StructuringElement& se, MutableGray8 dst);

  int width_ = 0, height_ = 0;
  std::unique_ptr<std::uint8_t[]> line_;  // one padded row
  Image<std::uint8_t> rows_, closed_;     // row-pass result; closing for the bottom-hat
};

}  // namespace seamhead
