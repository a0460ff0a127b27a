#include "algo/rectify.h"

#include <Eigen/Dense>
#include <cmath>

namespace seamhead {

void ComputeRectifyMap(const CameraModel& camera, const Eigen::Matrix3d& R, const Eigen::Matrix3d& P,
                       ImageView<float> map_x, ImageView<float> map_y) {
  // Rectified pixel -> ray in the rectified frame -> raw camera frame -> distort.
  const Eigen::Matrix3d back = R.transpose() * P.inverse();
  for (int y = 0; y < map_x.height; ++y) {
    float* mx = map_x.row(y);
    float* my = map_y.row(y);
    for (int x = 0; x < map_x.width; ++x) {
      const Eigen::Vector3d ray = back * Eigen::Vector3d(x, y, 1.0);
      if (ray.z() <= 0) {
        mx[x] = my[x] = -1e6f;
        continue;
      }
      const Eigen::Vector2d d = camera.Distort({ray.x() / ray.z(), ray.y() / ray.z()});
      mx[x] = static_cast<float>(camera.fx * d.x() + camera.cx);
      my[x] = static_cast<float>(camera.fy * d.y() + camera.cy);
    }
  }
}

Status RemapTable::Build(ImageView<const float> map_x, ImageView<const float> map_y, int src_width,
                         int src_height) {
  if (map_x.width != map_y.width || map_x.height != map_y.height || map_x.empty())
    return Status::Error(Code::kInvalidArgument, "rectification map x/y sizes differ or are empty");
  if (src_width <= 0 || src_height <= 0)
    return Status::Error(Code::kInvalidArgument, "source size %dx%d", src_width, src_height);
  width_ = map_x.width;
  height_ = map_x.height;
  src_width_ = src_width;
  src_height_ = src_height;
  entries_ = std::make_unique<Entry[]>(static_cast<std::size_t>(width_) * height_);

  // Bilinear weights for every (fx, fy) fraction, rounded so they sum to 2^15.
  for (int fy = 0; fy < kFractions; ++fy) {
    for (int fx = 0; fx < kFractions; ++fx) {
      const double ax = static_cast<double>(fx) / kFractions;
      const double ay = static_cast<double>(fy) / kFractions;
      const double w[4] = {(1 - ax) * (1 - ay), ax * (1 - ay), (1 - ax) * ay, ax * ay};
      std::int32_t* iw = weights_[fy * kFractions + fx];
      int sum = 0, largest = 0;
      for (int k = 0; k < 4; ++k) {
        iw[k] = static_cast<std::int32_t>(std::lround(w[k] * (1 << kWeightBits)));
        sum += iw[k];
        if (iw[k] > iw[largest]) largest = k;
      }
      iw[largest] += (1 << kWeightBits) - sum;
    }
  }

  for (int y = 0; y < height_; ++y) {
    for (int x = 0; x < width_; ++x) {
      Entry& e = entries_[static_cast<std::size_t>(y) * width_ + x];
      const double sx = map_x.at(x, y), sy = map_y.at(x, y);
      // Round to the 1/32 grid first, then split, as a fixed-point map does.
      const long ix = std::lrint(sx * kFractions);  // ties to even, as cvRound
      const long iy = std::lrint(sy * kFractions);
      const long x0 = ix >> kFractionBits;  // floor for negatives too
      const long y0 = iy >> kFractionBits;
      e.x0 = static_cast<std::int32_t>(std::max(-4L, std::min<long>(x0, src_width + 4)));
      e.y0 = static_cast<std::int32_t>(std::max(-4L, std::min<long>(y0, src_height + 4)));
      e.frac =
          static_cast<std::uint16_t>(((iy & (kFractions - 1)) << kFractionBits) | (ix & (kFractions - 1)));
      const bool all_in = x0 >= 0 && y0 >= 0 && x0 + 1 < src_width && y0 + 1 < src_height;
      const bool none_in = x0 + 1 < 0 || y0 + 1 < 0 || x0 >= src_width || y0 >= src_height;
      e.mode = all_in ? 0 : (none_in ? 2 : 1);
      e.pad = 0;
    }
  }
  return Status::Ok();
}

bool RemapTable::Covered(int x, int y) const {
  return entries_[static_cast<std::size_t>(y) * width_ + x].mode != 2;
}

Status RemapTable::Apply(Gray8 src, MutableGray8 dst) const {
  if (!entries_) return Status::Error(Code::kFailedPrecondition, "remap table not built");
  if (src.width != src_width_ || src.height != src_height_)
    return Status::Error(Code::kInvalidArgument, "remap: source is %dx%d, table expects %dx%d", src.width,
                         src.height, src_width_, src_height_);
  if (dst.width != width_ || dst.height != height_)
    return Status::Error(Code::kInvalidArgument, "remap: destination is %dx%d, table gives %dx%d", dst.width,
                         dst.height, width_, height_);
  constexpr int kHalf = 1 << (kWeightBits - 1);
  for (int y = 0; y < height_; ++y) {
    const Entry* e = &entries_[static_cast<std::size_t>(y) * width_];
    std::uint8_t* out = dst.row(y);
    for (int x = 0; x < width_; ++x) {
      const Entry& en = e[x];
      const std::int32_t* w = weights_[en.frac];
      if (en.mode == 0) {
        const std::uint8_t* p = src.row(en.y0) + en.x0;
        const std::uint8_t* q = p + src.stride;
        const int v = w[0] * p[0] + w[1] * p[1] + w[2] * q[0] + w[3] * q[1];
        out[x] = static_cast<std::uint8_t>((v + kHalf) >> kWeightBits);
      } else if (en.mode == 2) {
        out[x] = 0;
      } else {
        auto tap = [&](int sx, int sy) -> int {
          if (sx < 0 || sy < 0 || sx >= src_width_ || sy >= src_height_) return 0;
          return src.at(sx, sy);
        };
        const int v = w[0] * tap(en.x0, en.y0) + w[1] * tap(en.x0 + 1, en.y0) + w[2] * tap(en.x0, en.y0 + 1) +
                      w[3] * tap(en.x0 + 1, en.y0 + 1);
        out[x] = static_cast<std::uint8_t>((v + kHalf) >> kWeightBits);
      }
    }
  }
  return Status::Ok();
}

}  // namespace seamhead
