// Fixed-point rectification against OpenCV on the same maps.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <opencv2/calib3d.hpp>
#include <opencv2/core/eigen.hpp>
#include <opencv2/imgproc.hpp>

#include "algo/rectify.h"
#include "firmware/config/config_files.h"
#include "firmware/targets/sim/sim_files.h"
#include "tools/calibration_files.h"
#include "algo/stereo_rectify.h"

namespace seamhead::test_rectify {
namespace {

const std::string kSrc = SEAMHEAD_SOURCE_DIR;

struct Rig {
  StereoCalibration calib;
  Rectification rect;
};

Rig DefaultRig(double verge_override = -1) {
  auto rig = fw::LoadRig(kSrc + "/config/rig.yaml");
  EXPECT_TRUE(rig.ok()) << rig.status().message();
  if (verge_override >= 0) {
    const double half = 0.5 * verge_override * M_PI / 180.0;
    rig->head_from_left.linear() = Eigen::AngleAxisd(half, Eigen::Vector3d::UnitY()).toRotationMatrix();
    rig->head_from_right.linear() = Eigen::AngleAxisd(-half, Eigen::Vector3d::UnitY()).toRotationMatrix();
  }
  Rig r;
  r.calib = sim::TrueCalibration(*rig);
  auto rect = ComputeRectification(r.calib, 0.0);
  EXPECT_TRUE(rect.ok()) << rect.status().message();
  r.rect = *rect;
  return r;
}

cv::Mat TestImage(int w, int h) {
  // Sharp edges (checkerboard), smooth ramps and fine noise: worst cases for
  // interpolation differences.
  cv::Mat img(h, w, CV_8UC1);
  cv::RNG rng(7);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const int check = ((x / 23 + y / 19) % 2) ? 200 : 40;
      img.at<uchar>(y, x) = cv::saturate_cast<uchar>(check + (x % 97) - 48 + rng.uniform(-20, 20));
    }
  return img;
}

void Maps(const Rig& r, int cam, cv::Mat* mx, cv::Mat* my) {
  const int w = r.calib.width, h = r.calib.height;
  *mx = cv::Mat(h, w, CV_32FC1);
  *my = cv::Mat(h, w, CV_32FC1);
  const CameraModel& m = cam == 0 ? r.calib.left : r.calib.right;
  ComputeRectifyMap(m, cam == 0 ? r.rect.R1 : r.rect.R2, (cam == 0 ? r.rect.P1 : r.rect.P2).leftCols<3>(),
                    {mx->ptr<float>(), w, h, w}, {my->ptr<float>(), w, h, w});
}

TEST(Rectify, MapMatchesInitUndistortRectifyMap) {
  const Rig r = DefaultRig();
  for (int cam = 0; cam < 2; ++cam) {
    cv::Mat mx, my;
    Maps(r, cam, &mx, &my);
    const CameraModel& m = cam == 0 ? r.calib.left : r.calib.right;
    cv::Mat K, R, P, cx, cy;
    cv::eigen2cv(m.K(), K);
    cv::eigen2cv(Eigen::Matrix3d(cam == 0 ? r.rect.R1 : r.rect.R2), R);
    cv::eigen2cv(Eigen::Matrix<double, 3, 4>(cam == 0 ? r.rect.P1 : r.rect.P2), P);
    const cv::Mat D = (cv::Mat_<double>(1, 5) << m.k1, m.k2, m.p1, m.p2, m.k3);
    cv::initUndistortRectifyMap(K, D, R, P, mx.size(), CV_32FC1, cx, cy);
    double max_dx = 0, max_dy = 0;
    cv::minMaxLoc(cv::abs(mx - cx), nullptr, &max_dx);
    cv::minMaxLoc(cv::abs(my - cy), nullptr, &max_dy);
    EXPECT_LT(max_dx, 0.01) << "camera " << cam;
    EXPECT_LT(max_dy, 0.01) << "camera " << cam;
  }
}

TEST(Rectify, FixedPointRemapWithinOneDnOfCvRemap) {
  const Rig r = DefaultRig();
  const cv::Mat src = TestImage(r.calib.width, r.calib.height);
  for (int cam = 0; cam < 2; ++cam) {
    cv::Mat mx, my;
    Maps(r, cam, &mx, &my);
    RemapTable table;
    ASSERT_TRUE(table
                    .Build({mx.ptr<float>(), mx.cols, mx.rows, mx.cols},
                           {my.ptr<float>(), my.cols, my.rows, my.cols}, src.cols, src.rows)
                    .ok());
    cv::Mat ours(src.size(), CV_8UC1);
    ASSERT_TRUE(table
                    .Apply({src.ptr<uchar>(), src.cols, src.rows, static_cast<int>(src.step)},
                           {ours.ptr<uchar>(), ours.cols, ours.rows, static_cast<int>(ours.step)})
                    .ok());
    cv::Mat ref_float, ref_fixed, m1, m2;
    cv::remap(src, ref_float, mx, my, cv::INTER_LINEAR, cv::BORDER_CONSTANT, 0);
    cv::convertMaps(mx, my, m1, m2, CV_16SC2);
    cv::remap(src, ref_fixed, m1, m2, cv::INTER_LINEAR, cv::BORDER_CONSTANT, 0);
    double d_float = 0, d_fixed = 0;
    cv::Mat diff;
    cv::absdiff(ours, ref_float, diff);
    cv::minMaxLoc(diff, nullptr, &d_float);
    const double mean_float = cv::mean(diff)[0];
    cv::absdiff(ours, ref_fixed, diff);
    cv::minMaxLoc(diff, nullptr, &d_fixed);
    if (d_float > 1.0) {
      cv::Point where;
      cv::absdiff(ours, ref_float, diff);
      cv::minMaxLoc(diff, nullptr, nullptr, nullptr, &where);
      std::printf("max diff at %d,%d: ours %d cv %d map %.4f %.4f\n", where.x, where.y, ours.at<uchar>(where),
                  ref_float.at<uchar>(where), mx.at<float>(where), my.at<float>(where));
    }
    EXPECT_LE(d_float, 1.0) << "camera " << cam << " vs cv::remap with float maps";
    EXPECT_LE(d_fixed, 1.0) << "camera " << cam << " vs cv::remap with CV_16SC2 maps";
    EXPECT_LT(mean_float, 0.05);
    // The image is not trivially black: the test can fail.
    EXPECT_GT(cv::mean(ours)[0], 50.0);
  }
}

TEST(Rectify, RectifiedRowsAreEpipolarLines) {
  // A 3-D point lands on the same rectified row in both cameras.
  const Rig r = DefaultRig();
  cv::Mat mx[2], my[2];
  for (int cam = 0; cam < 2; ++cam) Maps(r, cam, &mx[cam], &my[cam]);
  for (const Eigen::Vector3d& p :
       {Eigen::Vector3d(10, -30, 600), Eigen::Vector3d(-80, 90, 650), Eigen::Vector3d(60, 120, 540)}) {
    const Eigen::Vector3d pl = r.rect.R1 * p;
    const Eigen::Vector3d ul = r.rect.P1 * pl.homogeneous();
    const Eigen::Vector3d ur = r.rect.P2 * pl.homogeneous();
    EXPECT_NEAR(ul.y() / ul.z(), ur.y() / ur.z(), 1e-6);
    // And the rectification map of the left camera sends that pixel to where
    // the raw camera sees the point.
    const int x = static_cast<int>(std::lround(ul.x() / ul.z())),
              y = static_cast<int>(std::lround(ul.y() / ul.z()));
    const Eigen::Vector3d ray =
        r.rect.R1.transpose() * r.rect.P1.leftCols<3>().inverse() * Eigen::Vector3d(x, y, 1);
    const Eigen::Vector2d raw = r.calib.left.Project(ray);
    EXPECT_NEAR(mx[0].at<float>(y, x), raw.x(), 1e-3);
    EXPECT_NEAR(my[0].at<float>(y, x), raw.y(), 1e-3);
  }
}

TEST(Rectify, StronglyVergedRigKeepsViewAndGivesNegativeDisparity) {
  const Rig r = DefaultRig(20.0);
  // Principal points are not forced equal: the far range maps to negative
  // disparities instead of cropping the common field of view.
  EXPECT_NE(r.rect.P1(0, 2), r.rect.P2(0, 2));
  EXPECT_LT(r.rect.DisparityAt(800.0), 0.0);
  EXPECT_GT(r.rect.DisparityAt(400.0), r.rect.DisparityAt(800.0));
}

TEST(Rectify, RejectsWrongSizes) {
  RemapTable t;
  Image<float> mx, my;
  mx.Allocate(32, 16);
  my.Allocate(32, 16);
  mx.Fill(3.f);
  my.Fill(3.f);
  ASSERT_TRUE(t.Build(mx.view(), my.view(), 40, 20).ok());
  Image<std::uint8_t> src, dst;
  src.Allocate(41, 20);
  dst.Allocate(32, 16);
  const Status s = t.Apply(src.view(), dst.view());
  EXPECT_EQ(s.code(), Code::kInvalidArgument);
  EXPECT_NE(std::string(s.message()).find("41x20"), std::string::npos) << s.message();
}

}  // namespace
}  // namespace seamhead::test_rectify
