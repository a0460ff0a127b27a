// Rigid registration (Kabsch) and the point-pair file: exact recovery,
// degenerate sets refused, outliers rejected by their residual.
#include <gtest/gtest.h>

#include <random>

#include "algo/rigid_fit.h"
#include "tools/handeye.h"
#include "tools/registration.h"
#include "test_util.h"

namespace seamhead::test_registration {
namespace {

using test::Contains;

Eigen::Isometry3d SomePose() {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = (Eigen::AngleAxisd(2.8, Eigen::Vector3d(0.2, -0.9, 0.3).normalized())).toRotationMatrix();
  T.translation() = Eigen::Vector3d(412.5, -80.25, 633.0);
  return T;
}

std::vector<Eigen::Vector3d> Cloud(int n, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-150, 150);
  std::vector<Eigen::Vector3d> p;
  for (int i = 0; i < n; ++i) p.emplace_back(u(rng), u(rng), 600 + 0.5 * u(rng));
  return p;
}

TEST(RigidFit, RecoversAKnownTransformExactly) {
  const Eigen::Isometry3d T = SomePose();
  const auto a = Cloud(8, 1);
  std::vector<Eigen::Vector3d> b;
  for (const auto& p : a) b.push_back(T * p);
  auto fit = FitRigid(a, b);
  ASSERT_TRUE(fit.ok()) << fit.status().message();
  EXPECT_LT((fit->transform.matrix() - T.matrix()).norm(), 1e-9);
  EXPECT_LT(fit->rms_mm, 1e-9);
  EXPECT_NEAR(fit->transform.linear().determinant(), 1.0, 1e-12);  // a rotation, never a reflection
}

TEST(RigidFit, RefusesDegenerateSets) {
  std::vector<Eigen::Vector3d> line, moved;
  for (int i = 0; i < 6; ++i) {
    line.emplace_back(10.0 * i, 5.0 * i, 600 + 2.0 * i);
    moved.push_back(SomePose() * line.back());
  }
  auto r = FitRigid(line, moved);
  ASSERT_FALSE(r.ok());
  EXPECT_TRUE(Contains(r.status().message(), "collinear")) << r.status().message();

  auto a = Cloud(5, 2);
  a[3] = a[1];
  std::vector<Eigen::Vector3d> b;
  for (const auto& p : a) b.push_back(SomePose() * p);
  r = FitRigid(a, b);
  ASSERT_FALSE(r.ok());
  EXPECT_TRUE(Contains(r.status().message(), "points 2 and 4 are the same point")) << r.status().message();
}

TEST(Registration, RejectsAnOutlierAndReportsHeldOutErrors) {
  const Eigen::Isometry3d T = SomePose();
  const auto cam = Cloud(12, 3);
  std::mt19937 rng(4);
  std::normal_distribution<double> noise(0, 0.05);
  std::vector<tools::PointPair> pairs;
  for (std::size_t i = 0; i < cam.size(); ++i) {
    Eigen::Vector3d robot = T * cam[i] + Eigen::Vector3d(noise(rng), noise(rng), noise(rng));
    if (i == 7) robot.x() += 6.0;  // a mistyped touch point
    pairs.push_back({cam[i], robot, static_cast<int>(i) + 2});
  }
  auto reg = tools::RegisterPoints(pairs);
  ASSERT_TRUE(reg.ok()) << reg.status().message();
  ASSERT_EQ(reg->rejected_lines.size(), 1u);
  EXPECT_EQ(reg->rejected_lines[0], 9);
  EXPECT_LT(reg->held_out.mean_abs.maxCoeff(), 0.1);
  EXPECT_LT(reg->held_out.max_abs.maxCoeff(), 0.3);
  EXPECT_LT((reg->robot_from_cam.translation() - T.translation()).norm(), 0.2);
}

TEST(Registration, PointFileErrorsNameTheLine) {
  const std::string dir = test::TempDir("points");
  auto p =
      test::WriteFile(dir, "a.csv", "x_cam,y_cam,z_cam,x_robot,y_robot,z_robot\n1,2,3,4,5,6\n1,2,3,4,5\n");
  auto r = tools::ReadPointPairs(p);
  ASSERT_FALSE(r.ok());
  EXPECT_TRUE(Contains(r.status().message(), p + ":3:")) << r.status().message();
  p = test::WriteFile(dir, "b.csv", "# two pairs only\n1,2,3,4,5,6\n7,8,9,1,2,3\n");
  r = tools::ReadPointPairs(p);
  ASSERT_FALSE(r.ok());
  EXPECT_TRUE(Contains(r.status().message(), "at least 4")) << r.status().message();
}

TEST(Registration, DegeneratePointFilesNameTheLines) {
  const std::string dir = test::TempDir("degenerate");
  auto p = test::WriteFile(
      dir, "dup.csv", "# duplicated\n0,0,600,1,2,3\n50,0,600,51,2,3\n0,40,610,1,42,13\n50,0,600,51,2,3\n");
  auto pairs = tools::ReadPointPairs(p);
  ASSERT_TRUE(pairs.ok());
  auto r = tools::RegisterPoints(*pairs);
  ASSERT_FALSE(r.ok());
  EXPECT_TRUE(Contains(r.status().message(), "lines 3 and 5 are the same point")) << r.status().message();
  p = test::WriteFile(dir, "line.csv",
                      "0,0,600,0,0,0\n10,0,600,10,0,0\n20,0,600,20,0,0\n30,0,600,30,0,0\n40,0,600,40,0,0\n");
  pairs = tools::ReadPointPairs(p);
  ASSERT_TRUE(pairs.ok());
  r = tools::RegisterPoints(*pairs);
  ASSERT_FALSE(r.ok());
  EXPECT_TRUE(Contains(r.status().message(), "collinear")) << r.status().message();
  EXPECT_TRUE(Contains(r.status().message(), "lines 1..5")) << r.status().message();
}

TEST(HandEye, StationFileRefusesBadRotations) {
  const std::string dir = test::TempDir("stations");
  const std::string head = "board: {cols: 9, rows: 6, square_mm: 30}\nstations:\n";
  const std::string ok =
      "  - {left: a.png, right: b.png, flange_position_mm: [1, 2, 3], flange_quaternion_wxyz: [1, 0, 0, "
      "0]}\n";
  auto p = test::WriteFile(dir, "a.yaml",
                           head + ok + ok +
                               "  - {left: a.png, right: b.png, flange_position_mm: [1, 2, 3], "
                               "flange_rotation: [1, 0, 0, 0, 1, 0, 0, 0.2, 1]}\n");
  auto r = tools::LoadStations(p);
  ASSERT_FALSE(r.ok());
  EXPECT_TRUE(Contains(r.status().message(), "stations[2].flange_rotation' is not a rotation matrix"))
      << r.status().message();
  p = test::WriteFile(dir, "b.yaml",
                      head + ok + ok +
                          "  - {left: a.png, right: b.png, flange_position_mm: [1, 2, 3], "
                          "flange_quaternion_wxyz: [0.9, 0.1, 0, 0]}\n");
  r = tools::LoadStations(p);
  ASSERT_FALSE(r.ok());
  EXPECT_TRUE(Contains(r.status().message(), "not a unit quaternion")) << r.status().message();
  p = test::WriteFile(dir, "c.yaml",
                      head + ok + ok + "  - {left: a.png, right: b.png, flange_position_mm: [1, 2, 3]}\n");
  r = tools::LoadStations(p);
  ASSERT_FALSE(r.ok());
  EXPECT_TRUE(Contains(r.status().message(), "needs exactly one of")) << r.status().message();
  p = test::WriteFile(dir, "d.yaml", head + ok + ok + ok);
  r = tools::LoadStations(p);
  ASSERT_TRUE(r.ok()) << r.status().message();
  EXPECT_EQ(r->stations.size(), 3u);
  EXPECT_EQ(r->stations[0].left, dir + "/a.png");
}

}  // namespace
}  // namespace seamhead::test_registration
