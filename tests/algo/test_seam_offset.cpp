// Taught seam offset: a taught S-seam and the same seam measured after a known rigid move (a few mm and a
// degree), sampled at 1 mm along arc length with a different phase, noisy, and only partly seen; a
// straight seam; seams that do not overlap. (With 0.05 mm independent noise per 1 mm sample the rotation
// error grows to about 0.06 deg on the partial seam: the S is nearly planar, the turn about its long axis
// has a short lever.)
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <cstdio>
#include <memory>
#include <vector>

#include "algo/bspline.h"
#include "algo/random.h"
#include "algo/seam_offset.h"

namespace seamhead::test_seam_offset {
namespace {

Eigen::Vector3d S(double t) {
  return {240 * t - 120, 25 * std::sin(2 * M_PI * t), 10 * t * t + 3 * std::sin(3 * M_PI * t)};
}

// Samples of S(t), t in [t0, t1], every `step` mm of arc length starting `phase` mm in.
std::vector<Eigen::Vector3d> ArcSamples(double t0, double t1, double step, double phase) {
  std::vector<Eigen::Vector3d> out;
  const int n = 200000;
  double s = 0, next = phase;
  Eigen::Vector3d prev = S(t0);
  for (int i = 1; i <= n; ++i) {
    const Eigen::Vector3d p = S(t0 + (t1 - t0) * i / n);
    const double d = (p - prev).norm();
    while (next <= s + d) {
      out.push_back(prev + (next - s) / d * (p - prev));
      next += step;
    }
    s += d;
    prev = p;
  }
  return out;
}

Eigen::Isometry3d KnownOffset() {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() =
      Eigen::AngleAxisd(1.0 * M_PI / 180, Eigen::Vector3d(0.3, -0.2, 1).normalized()).toRotationMatrix();
  T.translation() = Eigen::Vector3d(3.0, -2.0, 1.5);
  return T;
}

TEST(SeamOffset, RecoversAKnownMoveOfAnSSeam) {
  SeamOffsetEstimator est;
  ASSERT_TRUE(est.Configure(4096).ok());
  const std::vector<Eigen::Vector3d> taught = ArcSamples(0, 1, 1.0, 0.0);
  const Eigen::Isometry3d T = KnownOffset();
  for (const bool partial : {false, true}) {
    // Measured: the moved seam, 1 mm samples shifted by 0.37 mm, 0.02 mm noise per axis (a fitted path's
    // scatter); partly: 20 % .. 85 % of it.
    std::vector<Eigen::Vector3d> measured;
    Lcg rng(partial ? 5 : 4);
    for (const Eigen::Vector3d& p : partial ? ArcSamples(0.2, 0.85, 1.0, 0.37) : ArcSamples(0, 1, 1.0, 0.37))
      measured.push_back(T * p + 0.02 * Eigen::Vector3d(rng.Gaussian(), rng.Gaussian(), rng.Gaussian()));
    const Result<SeamOffset> r = est.Estimate(taught, measured);
    ASSERT_TRUE(r.ok()) << r.status().message();
    const Eigen::Isometry3d E = r->transform * T.inverse();  // identity if exact
    const double angle_err = Eigen::AngleAxisd(E.linear()).angle() * 180 / M_PI;
    double worst = 0;
    for (const Eigen::Vector3d& p : taught) worst = std::max(worst, (r->transform * p - T * p).norm());
    std::printf(
        "seam offset (%s): translation [%.3f %.3f %.3f] mm (true [3 -2 1.5]), rotation %.4f deg (true 1), "
        "rotation error %.4f deg, taught points moved %.4f mm off the truth at most; max deviation %.3f mm, "
        "rms %.3f mm, max offset before %.2f mm, %d pairs, %d iterations\n",
        partial ? "65 % seen" : "whole", r->translation_mm.x(), r->translation_mm.y(), r->translation_mm.z(),
        r->rotation_deg, angle_err, worst, r->max_deviation_mm, r->rms_mm, r->max_offset_mm, r->pairs,
        r->iterations);
    EXPECT_FALSE(r->straight);
    EXPECT_LT(angle_err, 0.05);
    EXPECT_LT(worst, 0.2);
    EXPECT_NEAR(r->rotation_deg, 1.0, 0.05);
    EXPECT_LT(r->max_deviation_mm, 0.1);
    EXPECT_GT(r->max_offset_mm, 3.0);
  }
}

TEST(SeamOffset, AStraightSeamGivesTheShiftAcrossItAndItsTurn) {
  SeamOffsetEstimator est;
  ASSERT_TRUE(est.Configure(1000).ok());
  std::vector<Eigen::Vector3d> taught, measured;
  const Eigen::Vector3d d = Eigen::Vector3d(1, 0.2, 0).normalized();
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(0.5 * M_PI / 180, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  T.translation() = Eigen::Vector3d(0, 2, -1);
  for (int i = 0; i <= 200; ++i) taught.push_back(i * 1.0 * d);
  for (int i = 20; i <= 180; ++i) measured.push_back(T * ((i + 0.4) * d));
  const Result<SeamOffset> r = est.Estimate(taught, measured);
  ASSERT_TRUE(r.ok()) << r.status().message();
  EXPECT_TRUE(r->straight);
  EXPECT_NEAR(r->rotation_deg, 0.5, 1e-6);
  // Every measured point lies on the moved taught line.
  EXPECT_LT(r->max_deviation_mm, 1e-6);
}

TEST(SeamOffset, DegenerateInputsFailClearly) {
  SeamOffsetEstimator est;
  std::vector<Eigen::Vector3d> a = ArcSamples(0, 1, 1.0, 0), b = a;
  EXPECT_EQ(est.Estimate(a, b).status().code(), Code::kFailedPrecondition);
  ASSERT_TRUE(est.Configure(1000).ok());
  const std::vector<Eigen::Vector3d> few(a.begin(), a.begin() + 3);
  Status s = est.Estimate(a, few).status();
  EXPECT_EQ(s.code(), Code::kInvalidArgument);
  EXPECT_STREQ(s.message(), "seam offset: 265 taught and 3 measured points, need 5 each");
  for (Eigen::Vector3d& p : b) p.z() += 100;
  s = est.Estimate(a, b).status();
  EXPECT_EQ(s.code(), Code::kInvalidArgument);
  EXPECT_STREQ(s.message(), "seam offset: 0 point pairs within 10.00 mm, need 5: the seams do not overlap");
  b = a;
  b[7].x() = NAN;
  EXPECT_STREQ(est.Estimate(a, b).status().message(), "seam offset: measured point 7 not finite");
  SeamOffsetConfig bad;
  bad.max_iterations = 0;
  EXPECT_EQ(est.Estimate(a, a, bad).status().code(), Code::kOutOfRange);
}

}  // namespace
}  // namespace seamhead::test_seam_offset
