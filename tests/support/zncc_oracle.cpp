#include "zncc_oracle.h"

#include <opencv2/calib3d.hpp>
#include <opencv2/core/eigen.hpp>
#include <opencv2/imgproc.hpp>

#include <cmath>
#include <limits>

#include "algo/sssd.h"

namespace seamhead::test {
namespace {

// Rectified float frames of one camera, each minus the per-pixel temporal mean.
std::vector<cv::Mat> RectifiedZeroMean(const std::vector<cv::Mat>& raw, const CameraModel& m,
                                       const Eigen::Matrix3d& R, const Eigen::Matrix<double, 3, 4>& P,
                                       cv::Size size) {
  cv::Mat K, Rm, Pm, mx, my;
  cv::eigen2cv(m.K(), K);
  cv::eigen2cv(R, Rm);
  cv::eigen2cv(P, Pm);
  const cv::Mat D = (cv::Mat_<double>(1, 5) << m.k1, m.k2, m.p1, m.p2, m.k3);
  cv::initUndistortRectifyMap(K, D, Rm, Pm, size, CV_32FC1, mx, my);
  std::vector<cv::Mat> out(raw.size());
  cv::Mat mean = cv::Mat::zeros(size, CV_32F);
  for (std::size_t t = 0; t < raw.size(); ++t) {
    cv::Mat f;
    raw[t].convertTo(f, CV_32F);
    cv::remap(f, out[t], mx, my, cv::INTER_LINEAR, cv::BORDER_CONSTANT, 0);
    mean += out[t];
  }
  mean /= static_cast<double>(raw.size());
  for (cv::Mat& f : out) f -= mean;
  return out;
}

cv::Mat BoxSum(const cv::Mat& in, int r) {
  cv::Mat out;
  cv::boxFilter(in, out, CV_32F, cv::Size(2 * r + 1, 2 * r + 1), cv::Point(-1, -1), false, cv::BORDER_CONSTANT);
  return out;
}

}  // namespace

Image<float> OracleMatch(const std::vector<cv::Mat>& left_raw, const std::vector<cv::Mat>& right_raw,
                         const StereoCalibration& calib, const Rectification& rect, const OracleConfig& c) {
  const cv::Size size(calib.width, calib.height);
  const int w = size.width, h = size.height, r = c.window_radius;
  const std::vector<cv::Mat> L = RectifiedZeroMean(left_raw, calib.left, rect.R1, rect.P1, size);
  const std::vector<cv::Mat> R = RectifiedZeroMean(right_raw, calib.right, rect.R2, rect.P2, size);
  cv::Mat el = cv::Mat::zeros(size, CV_32F), er = cv::Mat::zeros(size, CV_32F);
  for (std::size_t t = 0; t < L.size(); ++t) {
    el += L[t].mul(L[t]);
    er += R[t].mul(R[t]);
  }
  el = BoxSum(el, r);
  er = BoxSum(er, r);

  constexpr float kNone = -std::numeric_limits<float>::infinity();
  const float nan = std::numeric_limits<float>::quiet_NaN();
  cv::Mat best(size, CV_32F, cv::Scalar(kNone)), before(size, CV_32F, cv::Scalar(nan)),
      after(size, CV_32F, cv::Scalar(nan));
  cv::Mat best_d(size, CV_32S, cv::Scalar(INT32_MIN));
  cv::Mat rbest(size, CV_32F, cv::Scalar(kNone)), rbest_d(size, CV_32S, cv::Scalar(INT32_MIN));
  cv::Mat prev(size, CV_32F, cv::Scalar(nan)), corr(size, CV_32F), prod(size, CV_32F);
  for (int d = c.min_disparity; d < c.min_disparity + c.num_disparities; ++d) {
    // prod(x, y) = sum_t L(x, y, t) R(x - d, y, t); 0 where x - d is outside.
    prod.setTo(0);
    const int x0 = std::max(0, d), x1 = std::min(w, w + d);  // x - d in [0, w)
    for (std::size_t t = 0; t < L.size(); ++t)
      for (int y = 0; y < h; ++y) {
        const float* a = L[t].ptr<float>(y);
        const float* b = R[t].ptr<float>(y);
        float* p = prod.ptr<float>(y);
        for (int x = x0; x < x1; ++x) p[x] += a[x] * b[x - d];
      }
    const cv::Mat num = BoxSum(prod, r);
    for (int y = 0; y < h; ++y) {
      const float* nu = num.ptr<float>(y);
      const float* l = el.ptr<float>(y);
      const float* rr = er.ptr<float>(y);
      float* co = corr.ptr<float>(y);
      const float* pv = prev.ptr<float>(y);
      float* bc = best.ptr<float>(y);
      float* bb = before.ptr<float>(y);
      float* ba = after.ptr<float>(y);
      int* bd = best_d.ptr<int>(y);
      float* rb = rbest.ptr<float>(y);
      int* rd = rbest_d.ptr<int>(y);
      for (int x = 0; x < w; ++x) {
        co[x] = nan;
        // Whole windows inside both images only.
        const int xr = x - d;
        if (y < r || y >= h - r || x < r || x >= w - r || xr < r || xr >= w - r) continue;
        const float e = l[x] * rr[xr];
        if (!(e > 0)) continue;
        const float v = nu[x] / std::sqrt(e);
        co[x] = v;
        if (v > bc[x]) {
          bc[x] = v;
          bd[x] = d;
          bb[x] = pv[x];
          ba[x] = nan;
        } else if (bd[x] == d - 1) {
          ba[x] = v;
        }
        if (v > rb[xr]) {
          rb[xr] = v;
          rd[xr] = d;
        }
      }
    }
    std::swap(prev, corr);
  }

  Image<float> out;
  out.Allocate(w, h);
  out.Fill(kInvalidDisparity);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const int d = best_d.at<int>(y, x);
      const float c0 = best.at<float>(y, x);
      if (d == INT32_MIN || !(c0 >= c.min_correlation)) continue;
      const int xr = x - d;
      if (xr < 0 || xr >= w || std::abs(rbest_d.at<int>(y, xr) - d) > c.lr_tolerance_px) continue;
      const float cm = before.at<float>(y, x), cp = after.at<float>(y, x);
      double delta = 0;
      if (std::isfinite(cm) && std::isfinite(cp)) {
        const double denom = cm + cp - 2.0 * c0;
        if (denom < 0) delta = std::clamp(0.5 * (cm - cp) / denom, -0.5, 0.5);
      }
      out.view().at(x, y) = static_cast<float>(d + delta);
    }
  return out;
}

}  // namespace seamhead::test
