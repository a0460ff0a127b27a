// Canny edge detector (Canny 1986) on 8-bit images: optional Gaussian smoothing (sigma px, kernel
// 2*round(3 sigma)+1 taps, mirrored border, 8-bit fixed point), 3x3 Sobel gradients (replicated border),
// magnitude |gx|+|gy| or gx^2+gy^2, non-maximum suppression across the gradient direction quantised
// to 0/45/90/135 degrees (tan 22.5 in 17.15 fixed point), hysteresis: pixels above `high` seed edges
// that grow through 8-connected pixels above `low`. Thresholds, comparisons and tie rules are those of
// cv::Canny(image, edges, low, high, 3, l2_gradient), so with sigma 0 the edge map is OpenCV's bit for
// bit. Edges are 255, the rest 0. The gradients stay readable (dx(), dy()) for subpixel edge
// positions. Configure() allocates every buffer; Detect() does not.
#pragma once

#include <cstdint>
#include <memory>

#include "algo/core/image.h"
#include "algo/core/status.h"

namespace seamhead {

struct CannyConfig {
  double low = 60;           // hysteresis thresholds on the gradient magnitude (Sobel units); swapped if
  double high = 150;         // low > high, like OpenCV's
  bool l2_gradient = false;  // magnitude sqrt(gx^2 + gy^2) instead of |gx| + |gy|
  double sigma = 0;          // Gaussian smoothing before the gradients, px; 0 = none, else [0.3, 5]
};

Status ValidateCannyConfig(const CannyConfig& config);

class CannyDetector {
 public:
  Status Configure(int width, int height);
  // edges: same size as src (at most the configured size). Returns the number of edge pixels.
  Result<int> Detect(Gray8 src, const CannyConfig& config, MutableGray8 edges);

  // Sobel gradients of the last Detect() (of the smoothed image when sigma > 0).
  ImageView<const std::int16_t> dx() const { return {dx_.data(), w_, h_, w_}; }
  ImageView<const std::int16_t> dy() const { return {dy_.data(), w_, h_, w_}; }
  // The smoothed image of the last Detect() (the source itself when sigma is 0).
  Gray8 smoothed() const { return smoothed_view_; }

 private:
  void Smooth(Gray8 src, double sigma);
  void Sobel(Gray8 src);

  int width_ = 0, height_ = 0, w_ = 0, h_ = 0;
  Image<std::int16_t> dx_, dy_;
  Image<std::uint8_t> blurred_;
  Image<std::uint16_t> blur_rows_;
  Gray8 smoothed_view_;
  std::unique_ptr<std::int32_t[]> mag_;    // (width + 2) * (height + 2), zero border
  std::unique_ptr<std::uint8_t[]> map_;    // (width + 2) * (height + 2): 0 weak, 1 none, 2 edge
  std::unique_ptr<std::int32_t[]> stack_;  // width * height
};

}  // namespace seamhead
