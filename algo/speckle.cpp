#include "algo/speckle.h"

#include <cmath>

#include "algo/sssd.h"

namespace seamhead {

Status SpeckleFilter::Configure(int width, int height) {
  if (width <= 0 || height <= 0)
    return Status::Error(Code::kInvalidArgument, "speckle: size %dx%d", width, height);
  width_ = width;
  height_ = height;
  label_ = std::make_unique<std::int32_t[]>(static_cast<std::size_t>(width) * height);
  queue_ = std::make_unique<std::int32_t[]>(static_cast<std::size_t>(width) * height);
  return Status::Ok();
}

Status SpeckleFilter::Apply(ImageView<float> d, int min_region, float max_step, int* removed) {
  if (!label_) return Status::Error(Code::kFailedPrecondition, "speckle filter not configured");
  if (d.width != width_ || d.height != height_)
    return Status::Error(Code::kInvalidArgument, "speckle: disparity is %dx%d, configured %dx%d", d.width,
                         d.height, width_, height_);
  const int w = width_, h = height_;
  const std::size_t n = static_cast<std::size_t>(w) * h;
  for (std::size_t i = 0; i < n; ++i) label_[i] = 0;
  int next_label = 0, count = 0;
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      const std::int32_t start = y * w + x;
      if (label_[start] != 0 || !IsValidDisparity(d.row(y)[x])) continue;
      const std::int32_t lab = ++next_label;
      int head = 0, tail = 0;
      queue_[tail++] = start;
      label_[start] = lab;
      while (head < tail) {
        const std::int32_t p = queue_[head++];
        const int px = p % w, py = p / w;
        const float v = d.row(py)[px];
        const int nx[4] = {px - 1, px + 1, px, px};
        const int ny[4] = {py, py, py - 1, py + 1};
        for (int k = 0; k < 4; ++k) {
          if (nx[k] < 0 || ny[k] < 0 || nx[k] >= w || ny[k] >= h) continue;
          const std::int32_t q = ny[k] * w + nx[k];
          if (label_[q] != 0) continue;
          const float u = d.row(ny[k])[nx[k]];
          if (!IsValidDisparity(u) || std::abs(u - v) > max_step) continue;
          label_[q] = lab;
          queue_[tail++] = q;
        }
      }
      if (tail < min_region) {
        for (int i = 0; i < tail; ++i) d.row(queue_[i] / w)[queue_[i] % w] = kInvalidDisparity;
        count += tail;
      }
    }
  }
  if (removed) *removed = count;
  return Status::Ok();
}

}  // namespace seamhead
