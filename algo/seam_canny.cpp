#include "algo/seam_canny.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>

namespace seamhead {

namespace {

constexpr int kMaxGaussRadius = 16;

inline int Reflect101(int i, int n) {
  if (n == 1) return 0;
  while (i < 0 || i >= n) i = i < 0 ? -i : 2 * n - 2 - i;
  return i;
}

}  // namespace

Status ValidateCannyConfig(const CannyConfig& c) {
  if (!std::isfinite(c.low) || !std::isfinite(c.high) || c.low < 0 || c.high < 0)
    return Status::Error(Code::kOutOfRange, "canny: thresholds %g, %g must be finite and >= 0", c.low,
                         c.high);
  if (!std::isfinite(c.sigma) || (c.sigma != 0 && (c.sigma < 0.3 || c.sigma > 5)))
    return Status::Error(Code::kOutOfRange, "canny: sigma %g px, need 0 or [0.3, 5]", c.sigma);
  return Status::Ok();
}

Status CannyDetector::Configure(int width, int height) {
  if (width < 3 || height < 3 || width > 1 << 14 || height > 1 << 14)
    return Status::Error(Code::kInvalidArgument, "canny: image size %dx%d", width, height);
  width_ = width;
  height_ = height;
  dx_.Allocate(width, height);
  dy_.Allocate(width, height);
  blurred_.Allocate(width, height);
  blur_rows_.Allocate(width, height);
  const std::size_t padded = static_cast<std::size_t>(width + 2) * (height + 2);
  mag_ = std::make_unique<std::int32_t[]>(padded);
  map_ = std::make_unique<std::uint8_t[]>(padded);
  stack_ = std::make_unique<std::int32_t[]>(static_cast<std::size_t>(width) * height);
  return Status::Ok();
}

void CannyDetector::Smooth(Gray8 src, double sigma) {
  // Kernel size as OpenCV picks it for 8-bit images; weights in 8.8 fixed point summing to 256.
  int ksize = static_cast<int>(std::lround(sigma * 6 + 1)) | 1;
  ksize = std::min(ksize, 2 * kMaxGaussRadius + 1);
  const int r = ksize / 2;
  double g[2 * kMaxGaussRadius + 1], sum = 0;
  for (int k = -r; k <= r; ++k) sum += g[k + r] = std::exp(-0.5 * k * k / (sigma * sigma));
  int wt[2 * kMaxGaussRadius + 1], isum = 0;
  for (int k = 0; k < ksize; ++k) isum += wt[k] = static_cast<int>(std::lround(256 * g[k] / sum));
  wt[r] += 256 - isum;
  const int w = src.width, h = src.height;
  for (int y = 0; y < h; ++y) {
    const std::uint8_t* s = src.row(y);
    std::uint16_t* t = blur_rows_.data() + static_cast<std::size_t>(y) * w;
    for (int x = 0; x < w; ++x) {
      int acc = 0;
      if (x >= r && x + r < w) {
        for (int k = 0; k < ksize; ++k) acc += wt[k] * s[x - r + k];
      } else {
        for (int k = 0; k < ksize; ++k) acc += wt[k] * s[Reflect101(x - r + k, w)];
      }
      t[x] = static_cast<std::uint16_t>(acc);
    }
  }
  for (int y = 0; y < h; ++y) {
    const std::uint16_t* rows[2 * kMaxGaussRadius + 1];
    for (int k = 0; k < ksize; ++k)
      rows[k] = blur_rows_.data() + static_cast<std::size_t>(Reflect101(y - r + k, h)) * w;
    std::uint8_t* d = blurred_.data() + static_cast<std::size_t>(y) * w;
    for (int x = 0; x < w; ++x) {
      std::uint32_t acc = 1u << 15;
      for (int k = 0; k < ksize; ++k) acc += static_cast<std::uint32_t>(wt[k]) * rows[k][x];
      d[x] = static_cast<std::uint8_t>(std::min<std::uint32_t>(acc >> 16, 255));
    }
  }
  smoothed_view_ = Gray8{blurred_.data(), w, h, w};
}

void CannyDetector::Sobel(Gray8 src) {
  const int w = src.width, h = src.height;
  for (int y = 0; y < h; ++y) {
    const std::uint8_t* a = src.row(std::max(0, y - 1));
    const std::uint8_t* b = src.row(y);
    const std::uint8_t* c = src.row(std::min(h - 1, y + 1));
    std::int16_t* gx = dx_.data() + static_cast<std::size_t>(y) * w;
    std::int16_t* gy = dy_.data() + static_cast<std::size_t>(y) * w;
    auto at = [&](int x, int* col_sum, int* col_diff) {
      const int xx = std::clamp(x, 0, w - 1);
      *col_sum = a[xx] + 2 * b[xx] + c[xx];
      *col_diff = c[xx] - a[xx];
    };
    for (int x = 0; x < w; ++x) {
      int sl, dl, sr, dr, sm, dm;
      if (x > 0 && x + 1 < w) {
        sl = a[x - 1] + 2 * b[x - 1] + c[x - 1];
        sr = a[x + 1] + 2 * b[x + 1] + c[x + 1];
        dl = c[x - 1] - a[x - 1];
        dm = c[x] - a[x];
        dr = c[x + 1] - a[x + 1];
      } else {
        at(x - 1, &sl, &dl);
        at(x + 1, &sr, &dr);
        at(x, &sm, &dm);
      }
      gx[x] = static_cast<std::int16_t>(sr - sl);
      gy[x] = static_cast<std::int16_t>(dl + 2 * dm + dr);
    }
  }
}

Result<int> CannyDetector::Detect(Gray8 src, const CannyConfig& config, MutableGray8 edges) {
  if (!mag_) return Status::Error(Code::kFailedPrecondition, "canny: not configured");
  SH_TRY(ValidateCannyConfig(config));
  if (src.empty() || edges.empty()) return Status::Error(Code::kInvalidArgument, "canny: empty image");
  if (src.width != edges.width || src.height != edges.height)
    return Status::Error(Code::kInvalidArgument, "canny: source %dx%d, edges %dx%d", src.width, src.height,
                         edges.width, edges.height);
  if (src.width > width_ || src.height > height_ || src.width < 3 || src.height < 3)
    return Status::Error(Code::kInvalidArgument, "canny: image %dx%d outside 3x3 .. the configured %dx%d",
                         src.width, src.height, width_, height_);
  w_ = src.width;
  h_ = src.height;
  const int w = w_, h = h_, ms = w + 2;
  if (config.sigma > 0) {
    Smooth(src, config.sigma);
  } else {
    smoothed_view_ = src;
  }
  Sobel(smoothed_view_);

  double lo = config.low, hi = config.high;
  if (lo > hi) std::swap(lo, hi);
  if (config.l2_gradient) {
    lo = std::min(32767.0, lo);
    hi = std::min(32767.0, hi);
    lo *= lo;
    hi *= hi;
  }
  const int low = static_cast<int>(std::floor(lo)), high = static_cast<int>(std::floor(hi));

  std::int32_t* mag = mag_.get();
  std::uint8_t* map = map_.get();
  std::memset(mag, 0, sizeof(std::int32_t) * ms);
  std::memset(mag + static_cast<std::size_t>(h + 1) * ms, 0, sizeof(std::int32_t) * ms);
  std::memset(map, 1, ms);
  std::memset(map + static_cast<std::size_t>(h + 1) * ms, 1, ms);
  for (int y = 0; y < h; ++y) {
    const std::int16_t* gx = dx_.data() + static_cast<std::size_t>(y) * w;
    const std::int16_t* gy = dy_.data() + static_cast<std::size_t>(y) * w;
    std::int32_t* m = mag + static_cast<std::size_t>(y + 1) * ms + 1;
    m[-1] = m[w] = 0;
    if (config.l2_gradient) {
      for (int x = 0; x < w; ++x) m[x] = int(gx[x]) * gx[x] + int(gy[x]) * gy[x];
    } else {
      for (int x = 0; x < w; ++x) m[x] = std::abs(int(gx[x])) + std::abs(int(gy[x]));
    }
  }

  // Non-maximum suppression; strong survivors seed the hysteresis stack.
  constexpr int kShift = 15;
  const int tg22 = static_cast<int>(0.4142135623730950488 * (1 << kShift) + 0.5);
  int top = 0;
  for (int y = 0; y < h; ++y) {
    const std::int16_t* gx = dx_.data() + static_cast<std::size_t>(y) * w;
    const std::int16_t* gy = dy_.data() + static_cast<std::size_t>(y) * w;
    const std::int32_t* m = mag + static_cast<std::size_t>(y + 1) * ms + 1;
    const std::int32_t* up = m - ms;
    const std::int32_t* down = m + ms;
    std::uint8_t* mp = map + static_cast<std::size_t>(y + 1) * ms + 1;
    mp[-1] = mp[w] = 1;
    for (int x = 0; x < w; ++x) {
      const int v = m[x];
      bool keep = false;
      if (v > low) {
        const int xs = gx[x], ys = gy[x];
        const int ax = std::abs(xs), ay = std::abs(ys) << kShift;
        const int tg22x = ax * tg22;
        if (ay < tg22x) {
          keep = v > m[x - 1] && v >= m[x + 1];
        } else {
          const int tg67x = tg22x + (ax << (kShift + 1));
          if (ay > tg67x) {
            keep = v > up[x] && v >= down[x];
          } else {
            const int s = (xs ^ ys) < 0 ? -1 : 1;
            keep = v > up[x - s] && v > down[x + s];
          }
        }
      }
      if (!keep) {
        mp[x] = 1;
      } else if (v > high) {
        mp[x] = 2;
        stack_[top++] = static_cast<std::int32_t>((y + 1) * ms + x + 1);
      } else {
        mp[x] = 0;
      }
    }
  }
  // Hysteresis: every weak pixel 8-connected to an edge becomes an edge (each pixel is pushed once).
  const int offsets[8] = {-1, 1, -ms - 1, -ms, -ms + 1, ms - 1, ms, ms + 1};
  while (top > 0) {
    const std::int32_t p = stack_[--top];
    for (int k = 0; k < 8; ++k) {
      const std::int32_t q = p + offsets[k];
      if (map[q] == 0) {
        map[q] = 2;
        stack_[top++] = q;
      }
    }
  }
  int count = 0;
  for (int y = 0; y < h; ++y) {
    const std::uint8_t* mp = map + static_cast<std::size_t>(y + 1) * ms + 1;
    std::uint8_t* e = edges.row(y);
    for (int x = 0; x < w; ++x) {
      const bool on = mp[x] == 2;
      e[x] = on ? 255 : 0;
      count += on;
    }
  }
  return count;
}

}  // namespace seamhead
