// Disparity -> points through Q and a rigid transform, against OpenCV's
// reprojectImageTo3D on the same Q.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <opencv2/calib3d.hpp>
#include <opencv2/core/eigen.hpp>

#include "algo/sssd.h"
#include "algo/triangulate.h"

namespace seamhead::test_triangulate {
namespace {

TEST(Triangulate, MatchesReprojectImageTo3DAndMovesIntoTheRobotFrame) {
  const int w = 64, h = 48;
  Eigen::Matrix4d Q = Eigen::Matrix4d::Zero();
  const double f = 1600, cx = 31.5, cy = 23.5, b = 150, dcx = 7;
  Q << 1, 0, 0, -cx, 0, 1, 0, -cy, 0, 0, 0, f, 0, 0, 1.0 / b, -dcx / b;
  Image<float> d;
  d.Allocate(w, h);
  std::vector<std::uint8_t> g(w * h);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      d.view().at(x, y) = (x + y) % 5 == 0 ? kInvalidDisparity : 380.0f + 0.3f * x - 0.2f * y;
      g[y * w + x] = static_cast<std::uint8_t>(x + 2 * y);
    }
  Eigen::Matrix4d robot_from_rect = Eigen::Matrix4d::Identity();
  robot_from_rect.topLeftCorner<3, 3>() = Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  robot_from_rect.topRightCorner<3, 1>() = Eigen::Vector3d(10, -20, 600);
  std::vector<float> xyz(3 * w * h);
  std::vector<std::uint8_t> gray(w * h);
  std::vector<std::int32_t> pix(w * h);
  PointBuffer out{xyz.data(), gray.data(), pix.data(), w * h, 0};
  ASSERT_TRUE(DisparityToPoints(d.view(), {g.data(), w, h, w}, Q, robot_from_rect, &out).ok());

  cv::Mat disp(h, w, CV_32FC1, d.data()), Qcv, ref;
  cv::eigen2cv(Q, Qcv);
  cv::reprojectImageTo3D(disp, ref, Qcv, false, CV_32F);
  int expected = 0;
  double worst = 0;
  for (int i = 0; i < out.count; ++i) {
    const int x = pix[i] % w, y = pix[i] / w;
    ASSERT_TRUE(IsValidDisparity(d.view().at(x, y)));
    const cv::Vec3f r = ref.at<cv::Vec3f>(y, x);
    const Eigen::Vector3d want = (robot_from_rect * Eigen::Vector4d(r[0], r[1], r[2], 1)).head<3>();
    const Eigen::Vector3d got(xyz[3 * i], xyz[3 * i + 1], xyz[3 * i + 2]);
    worst = std::max(worst, (got - want).norm());
    EXPECT_EQ(gray[i], g[pix[i]]);
  }
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) expected += IsValidDisparity(d.view().at(x, y));
  EXPECT_EQ(out.count, expected);
  EXPECT_LT(worst, 1e-3) << "mm";
}

TEST(Triangulate, RefusesAShortBufferAndAWrongGrayImage) {
  Image<float> d;
  d.Allocate(8, 8);
  d.Fill(100.0f);
  std::vector<float> xyz(3 * 10);
  PointBuffer small{xyz.data(), nullptr, nullptr, 10, 0};
  EXPECT_EQ(DisparityToPoints(d.view(), {}, Eigen::Matrix4d::Identity(), Eigen::Matrix4d::Identity(), &small).code(),
            Code::kResourceExhausted);
  std::vector<std::uint8_t> g(4);
  EXPECT_EQ(DisparityToPoints(d.view(), {g.data(), 2, 2, 2}, Eigen::Matrix4d::Identity(), Eigen::Matrix4d::Identity(),
                              &small)
                .code(),
            Code::kInvalidArgument);
}

}  // namespace
}  // namespace seamhead::test_triangulate
