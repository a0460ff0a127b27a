// The one place where seamhead's image views meet OpenCV (host tools only):
// a cv::Mat header over a view's pixels, no copy.
#pragma once

#include <opencv2/core.hpp>

#include "algo/core/image.h"

namespace seamhead::tools {

// The Mat shares the pixels: it must not outlive the view's storage, and
// OpenCV must only read it.
inline cv::Mat AsMat(Gray8 g) {
  return cv::Mat(g.height, g.width, CV_8UC1, const_cast<std::uint8_t*>(g.data), static_cast<size_t>(g.stride));
}
inline cv::Mat AsMat(MutableGray8 g) {
  return cv::Mat(g.height, g.width, CV_8UC1, g.data, static_cast<size_t>(g.stride));
}

}  // namespace seamhead::tools
