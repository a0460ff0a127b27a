// Rigid-body helpers shared by the head and the tools.
#include <gtest/gtest.h>

#include <cmath>

#include "algo/geometry.h"
#include "algo/random.h"

namespace seamhead::test_geometry {
namespace {

TEST(Geometry, RotationChecks) {
  EXPECT_TRUE(IsRotation(Eigen::Matrix3d::Identity()));
  EXPECT_TRUE(IsRotation(RotationFromRpyDeg(10, -20, 170)));
  Eigen::Matrix3d mirror = Eigen::Matrix3d::Identity();
  mirror(2, 2) = -1;
  EXPECT_FALSE(IsRotation(mirror)) << "a reflection is not a rotation";
  Eigen::Matrix3d skew = Eigen::Matrix3d::Identity();
  skew(0, 1) = 0.01;
  EXPECT_FALSE(IsRotation(skew));
  Eigen::Matrix3d nan = Eigen::Matrix3d::Identity();
  nan(1, 1) = NAN;
  EXPECT_FALSE(IsRotation(nan));
  Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
  T.topRightCorner<3, 1>() = Eigen::Vector3d(1, 2, 3);
  EXPECT_TRUE(IsRigid(T));
  T(3, 0) = 1e-3;
  EXPECT_FALSE(IsRigid(T));
}

TEST(Geometry, RpyIsRzRyRxInDegrees) {
  const Eigen::Matrix3d R = RotationFromRpyDeg(30, 0, 0);
  EXPECT_NEAR(R(1, 1), std::cos(M_PI / 6), 1e-12);
  EXPECT_NEAR(R(2, 1), std::sin(M_PI / 6), 1e-12);
  const Eigen::Matrix3d Z = RotationFromRpyDeg(0, 0, 90);
  EXPECT_NEAR((Z * Eigen::Vector3d::UnitX() - Eigen::Vector3d::UnitY()).norm(), 0, 1e-12);
  // Order: x first, then y, then z.
  const Eigen::Matrix3d A = RotationFromRpyDeg(10, 20, 30);
  const Eigen::Matrix3d B = RotationFromRpyDeg(0, 0, 30) * RotationFromRpyDeg(0, 20, 0) * RotationFromRpyDeg(10, 0, 0);
  EXPECT_LT((A - B).norm(), 1e-12);
}

TEST(Geometry, FlangePoseParsesAndRefusesWithTheText) {
  auto f = ParseFlangePose("100,0,600,0,1,0,0");
  ASSERT_TRUE(f.ok()) << f.status().message();
  EXPECT_NEAR(f->linear()(1, 1), -1.0, 1e-12);  // 180 degrees about x
  EXPECT_NEAR(f->translation().z(), 600, 1e-12);
  auto bad = ParseFlangePose("1,2,3,0.5,0,0,0");
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(std::string(bad.status().message()).find("'1,2,3,0.5,0,0,0'"), std::string::npos) << bad.status().message();
  EXPECT_NE(std::string(bad.status().message()).find("norm"), std::string::npos);
  EXPECT_FALSE(ParseFlangePose("1,2,3").ok());
  EXPECT_FALSE(ParseFlangePose("1,2,3,1,0,0,0,9").ok()) << "trailing values are refused";
  EXPECT_FALSE(ParseFlangePose("nan,2,3,1,0,0,0").ok());
}

TEST(Geometry, FlangePoseMovesTheCameraIntoTheBase) {
  StereoCalibration c;
  EXPECT_EQ(ApplyFlangePose(Eigen::Isometry3d::Identity(), &c).code(), Code::kFailedPrecondition);
  c.has_flange_from_cam = true;
  c.flange_from_cam(2, 3) = 50;  // camera 50 mm along the flange z
  Eigen::Isometry3d base_flange = Eigen::Isometry3d::Identity();
  base_flange.translation() = Eigen::Vector3d(400, 0, 300);
  ASSERT_TRUE(ApplyFlangePose(base_flange, &c).ok());
  EXPECT_NEAR((c.robot_from_cam.topRightCorner<3, 1>() - Eigen::Vector3d(400, 0, 350)).norm(), 0, 1e-12);
}

TEST(Random, DeterministicAndNormal) {
  Lcg a(7), b(7);
  for (int i = 0; i < 10; ++i) EXPECT_EQ(a.Next(), b.Next());
  Lcg g(3);
  double s = 0, s2 = 0;
  const int n = 20000;
  for (int i = 0; i < n; ++i) {
    const double z = g.Gaussian();
    ASSERT_TRUE(std::isfinite(z));
    s += z;
    s2 += z * z;
  }
  EXPECT_NEAR(s / n, 0, 0.03);
  EXPECT_NEAR(s2 / n, 1, 0.05);
  std::uint32_t x = 1;
  EXPECT_NE(XorShift32(x), 1u);
}

}  // namespace
}  // namespace seamhead::test_geometry
