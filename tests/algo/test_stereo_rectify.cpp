// In-house stereo rectification against cv::stereoRectify (flags 0, newImageSize = imageSize).
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <opencv2/calib3d.hpp>
#include <opencv2/core/eigen.hpp>

#include "algo/stereo_rectify.h"

namespace seamhead::test_stereo_rectify {
namespace {

constexpr double kDeg = M_PI / 180.0;

CameraModel Camera(int w, int h, double fx, double fy, double cx, double cy, double k1, double k2, double p1,
                   double p2) {
  CameraModel c;
  c.width = w;
  c.height = h;
  c.fx = fx;
  c.fy = fy;
  c.cx = cx;
  c.cy = cy;
  c.k1 = k1;
  c.k2 = k2;
  c.p1 = p1;
  c.p2 = p2;
  return c;
}

// Head frame: x toward the right camera; each camera toed in by half the vergence about y, the right one
// with an extra rotation Rz * Ry * Rx (degrees), as the simulator builds the rig (config/rig.yaml).
StereoCalibration Rig(const CameraModel& left, const CameraModel& right, double baseline_mm, double verge_deg,
                      const Eigen::Vector3d& extra_deg) {
  Eigen::Isometry3d head_from_left = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d head_from_right = Eigen::Isometry3d::Identity();
  head_from_left.translation() = Eigen::Vector3d(-0.5 * baseline_mm, 0, 0);
  head_from_left.linear() =
      Eigen::AngleAxisd(0.5 * verge_deg * kDeg, Eigen::Vector3d::UnitY()).toRotationMatrix();
  head_from_right.translation() = Eigen::Vector3d(0.5 * baseline_mm, 0, 0);
  head_from_right.linear() = (Eigen::AngleAxisd(-0.5 * verge_deg * kDeg, Eigen::Vector3d::UnitY()) *
                              Eigen::AngleAxisd(extra_deg.z() * kDeg, Eigen::Vector3d::UnitZ()) *
                              Eigen::AngleAxisd(extra_deg.y() * kDeg, Eigen::Vector3d::UnitY()) *
                              Eigen::AngleAxisd(extra_deg.x() * kDeg, Eigen::Vector3d::UnitX()))
                                 .toRotationMatrix();
  const Eigen::Isometry3d right_from_left = head_from_right.inverse() * head_from_left;
  StereoCalibration c;
  c.width = left.width;
  c.height = left.height;
  c.left = left;
  c.right = right;
  c.R = right_from_left.linear();
  c.T = right_from_left.translation();
  return c;
}

// The simulated head's true calibration (config/rig.yaml).
StereoCalibration SimRig() {
  return Rig(Camera(1280, 1024, 1600.0, 1600.5, 643.2, 509.1, -0.085, 0.11, 0.0004, -0.0003),
             Camera(1280, 1024, 1603.8, 1604.1, 636.9, 515.4, -0.081, 0.10, -0.0002, 0.0005), 150.0, 8.0,
             {0.15, -0.1, 0.2});
}

StereoCalibration StrongDistortionRig() {
  StereoCalibration c = SimRig();
  c.left.k1 = c.right.k1 = -0.3;
  c.left.k2 = c.right.k2 = 0.12;
  return c;
}

// Verged, and the right camera turned noticeably about x and z.
StereoCalibration TiltedRig() {
  return Rig(Camera(1280, 1024, 2400.0, 2400.8, 640.5, 511.2, -0.08, 0.1, 1e-4, -1e-4),
             Camera(1280, 1024, 2398.1, 2398.6, 637.9, 514.0, -0.078, 0.09, -1e-4, 1e-4), 150.0, 8.0,
             {1.1, 0.3, -0.9});
}

// Like OpenCV's sample stereo pair (samples/data/left*.jpg): 640x480, strong barrel distortion, 33 mm.
StereoCalibration OpenCvSampleRig() {
  StereoCalibration c;
  c.width = 640;
  c.height = 480;
  c.left = Camera(640, 480, 530.2, 529.7, 322.1, 245.6, -0.28, 0.1, 1.2e-3, -4e-4);
  c.right = Camera(640, 480, 533.9, 533.4, 319.8, 241.3, -0.27, 0.08, -6e-4, 3e-4);
  c.R = (Eigen::AngleAxisd(0.012, Eigen::Vector3d::UnitX()) *
         Eigen::AngleAxisd(-0.006, Eigen::Vector3d::UnitY()) *
         Eigen::AngleAxisd(0.003, Eigen::Vector3d::UnitZ()))
            .toRotationMatrix();
  c.T = Eigen::Vector3d(-33.3, 0.22, -0.15);
  return c;
}

Rectification OpenCvRectification(const StereoCalibration& c, double alpha) {
  cv::Mat M1, M2, R, T;
  cv::eigen2cv(c.left.K(), M1);
  cv::eigen2cv(c.right.K(), M2);
  cv::eigen2cv(c.R, R);
  const Eigen::Vector3d t = c.T;
  cv::eigen2cv(t, T);
  const cv::Mat D1 = (cv::Mat_<double>(1, 5) << c.left.k1, c.left.k2, c.left.p1, c.left.p2, c.left.k3);
  const cv::Mat D2 = (cv::Mat_<double>(1, 5) << c.right.k1, c.right.k2, c.right.p1, c.right.p2, c.right.k3);
  cv::Mat R1, R2, P1, P2, Q;
  cv::stereoRectify(M1, D1, M2, D2, cv::Size(c.width, c.height), R, T, R1, R2, P1, P2, Q, 0, alpha,
                    cv::Size(c.width, c.height));
  Rectification r;
  cv::cv2eigen(R1, r.R1);
  cv::cv2eigen(R2, r.R2);
  cv::cv2eigen(P1, r.P1);
  cv::cv2eigen(P2, r.P2);
  cv::cv2eigen(Q, r.Q);
  return r;
}

template <typename A, typename B>
double MaxAbsDiff(const A& a, const B& b) {
  return (a - b).cwiseAbs().maxCoeff();
}

// Largest |a - b| / max(|a|, |b|) over the entries; entries that are zero in both count as equal.
template <typename A, typename B>
double MaxRelDiff(const A& a, const B& b) {
  double worst = 0;
  for (int i = 0; i < a.rows(); ++i)
    for (int j = 0; j < a.cols(); ++j) {
      const double scale = std::max(std::abs(a(i, j)), std::abs(b(i, j)));
      if (scale > 0) worst = std::max(worst, std::abs(a(i, j) - b(i, j)) / scale);
    }
  return worst;
}

void ExpectMatchesOpenCv(const char* name, const StereoCalibration& calib, double alpha) {
  SCOPED_TRACE(name);
  const Result<Rectification> mine = ComputeRectification(calib, alpha);
  ASSERT_TRUE(mine.ok()) << mine.status().message();
  const Rectification cv = OpenCvRectification(calib, alpha);
  const double dr = std::max(MaxAbsDiff(mine->R1, cv.R1), MaxAbsDiff(mine->R2, cv.R2));
  const double dp = std::max(MaxRelDiff(mine->P1, cv.P1), MaxRelDiff(mine->P2, cv.P2));
  const double dq = MaxRelDiff(mine->Q, cv.Q);
  std::printf("  %-22s alpha %4.2f: max |dR| %.2e, max rel dP %.2e, max rel dQ %.2e (f %.4f, OpenCV %.4f)\n",
              name, alpha, dr, dp, dq, mine->focal(), cv.focal());
  EXPECT_LE(dr, 1e-9);
  EXPECT_LE(dp, 1e-6);
  EXPECT_LE(dq, 1e-6);
}

TEST(StereoRectify, SimulatedRigMatchesOpenCv) {
  for (double alpha : {0.0, 0.5, 1.0}) ExpectMatchesOpenCv("simulated rig", SimRig(), alpha);
}

TEST(StereoRectify, StrongDistortionMatchesOpenCv) {
  for (double alpha : {0.0, 0.5, 1.0}) ExpectMatchesOpenCv("k1 -0.3, k2 0.12", StrongDistortionRig(), alpha);
}

TEST(StereoRectify, TiltedRightCameraMatchesOpenCv) {
  for (double alpha : {0.0, 0.5, 1.0}) ExpectMatchesOpenCv("right turned about x, z", TiltedRig(), alpha);
}

TEST(StereoRectify, OpenCvSampleCalibrationMatchesOpenCv) {
  for (double alpha : {0.0, 0.25, 0.5, 1.0}) ExpectMatchesOpenCv("640x480 sample", OpenCvSampleRig(), alpha);
}

TEST(StereoRectify, NoScalingMatchesOpenCv) {
  ExpectMatchesOpenCv("simulated rig", SimRig(), -1.0);
  ExpectMatchesOpenCv("640x480 sample", OpenCvSampleRig(), -1.0);
}

TEST(StereoRectify, RectifiedRowsAgree) {
  for (const StereoCalibration& calib : {SimRig(), StrongDistortionRig(), TiltedRig(), OpenCvSampleRig()}) {
    const Result<Rectification> r = ComputeRectification(calib, 0.0);
    ASSERT_TRUE(r.ok()) << r.status().message();
    const Eigen::Matrix3d K1 = r->P1.leftCols<3>(), K2 = r->P2.leftCols<3>();
    double worst = 0;
    int seen = 0;
    for (double z = 300; z <= 900; z += 150)
      for (double y = -0.25; y <= 0.25; y += 0.05)
        for (double x = -0.3; x <= 0.3; x += 0.05) {
          const Eigen::Vector3d p_left(x * z, y * z, z);
          const Eigen::Vector3d p_right = calib.R * p_left + calib.T;
          // Raw (distorted) pixels of both cameras, then each through its rectifying rotation and P.
          const Eigen::Vector2d raw_left = calib.left.Project(p_left);
          const Eigen::Vector2d raw_right = calib.right.Project(p_right);
          const Eigen::Vector3d l = K1 * (r->R1 * calib.left.Ray(raw_left));
          const Eigen::Vector3d rr = K2 * (r->R2 * calib.right.Ray(raw_right));
          worst = std::max(worst, std::abs(l.y() / l.z() - rr.y() / rr.z()));
          ++seen;
        }
    EXPECT_GT(seen, 300);
    EXPECT_LE(worst, 1e-6);
    std::printf("  rectified rows: max |y_left - y_right| %.2e px over %d points\n", worst, seen);
  }
}

TEST(StereoRectify, RefusesDegenerateBaseline) {
  for (const Eigen::Vector3d& T : {Eigen::Vector3d::Zero().eval(), Eigen::Vector3d(-0.6, 0.1, 0.0)}) {
    StereoCalibration calib = SimRig();
    calib.T = T;
    const Result<Rectification> r = ComputeRectification(calib, 0.0);
    ASSERT_FALSE(r.ok());
    EXPECT_EQ(r.status().code(), Code::kInvalidArgument);
    EXPECT_NE(std::strstr(r.status().message(), "rectification: baseline"), nullptr) << r.status().message();
    EXPECT_NE(std::strstr(r.status().message(), "mm is degenerate"), nullptr) << r.status().message();
  }
}

TEST(StereoRectify, RefusesVerticallyStackedCameras) {
  StereoCalibration calib = SimRig();
  calib.R = Eigen::Matrix3d::Identity();
  calib.T = Eigen::Vector3d(3.0, -150.0, 1.0);
  const Result<Rectification> r = ComputeRectification(calib, 0.0);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), Code::kInvalidArgument);
  EXPECT_STREQ(r.status().message(),
               "rectification: cameras are stacked vertically; only horizontal rigs are supported");
}

}  // namespace
}  // namespace seamhead::test_stereo_rectify
