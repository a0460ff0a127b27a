// 3-D seam curve: cubic B-spline least-squares fits of noisy samples of known curves (distance to the
// true curve, tangent error, length), resampling at 1 mm along arc length (spacing), and the degenerate
// inputs.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <memory>
#include <vector>

#include "algo/bspline.h"
#include "algo/random.h"

namespace seamhead::test_seam_curve {
namespace {

// An S-shaped seam in space, t in [0, 1]: 240 mm along x, +-25 mm in y, a gentle rise in z.
Eigen::Vector3d S(double t) {
  return {240 * t - 120, 25 * std::sin(2 * M_PI * t), 10 * t * t + 3 * std::sin(3 * M_PI * t)};
}
Eigen::Vector3d SDerivative(double t) {
  return {240, 50 * M_PI * std::cos(2 * M_PI * t), 20 * t + 9 * M_PI * std::cos(3 * M_PI * t)};
}

// Distance of p to the true curve: nearest of a dense sampling, refined by Newton on the parameter.
double DistanceToS(const Eigen::Vector3d& p, double* t_out = nullptr) {
  double best = 1e18, bt = 0;
  for (int i = 0; i <= 4000; ++i) {
    const double t = i / 4000.0, d = (S(t) - p).squaredNorm();
    if (d < best) best = d, bt = t;
  }
  for (int it = 0; it < 20; ++it) {
    const double h = 1e-6;
    const double f = (S(bt) - p).dot(SDerivative(bt));
    const double df =
        ((S(bt + h) - p).dot(SDerivative(bt + h)) - (S(bt - h) - p).dot(SDerivative(bt - h))) / (2 * h);
    if (df <= 0) break;
    bt = std::clamp(bt - f / df, 0.0, 1.0);
  }
  if (t_out) *t_out = bt;
  return (S(bt) - p).norm();
}

double TrueLength() {
  double L = 0;
  for (int i = 0; i < 200000; ++i) L += (S((i + 1) / 200000.0) - S(i / 200000.0)).norm();
  return L;
}

std::vector<Eigen::Vector3d> NoisySamples(double spacing_mm, double noise_mm, std::uint32_t seed) {
  std::vector<Eigen::Vector3d> pts;
  Lcg rng(seed);
  const double L = TrueLength();
  const int n = static_cast<int>(L / spacing_mm);
  for (int i = 0; i <= n; ++i) {
    const double t = static_cast<double>(i) / n;  // nearly uniform in arc length is not needed
    pts.push_back(S(t) + noise_mm * Eigen::Vector3d(rng.Gaussian(), rng.Gaussian(), rng.Gaussian()));
  }
  return pts;
}

TEST(SeamCurve, FitsANoisySSeamAndResamplesItEveryMillimetre) {
  BSplineFitter fitter;
  ASSERT_TRUE(fitter.Configure(8192).ok());
  auto curve = std::make_unique<BSplineCurve>();
  auto samples = std::make_unique<PathSample[]>(limits::kMaxSeamPathPoints);
  const double L = TrueLength();
  for (const auto knots : {BSplineFitConfig::Knots::kAveraged, BSplineFitConfig::Knots::kUniform}) {
    const std::vector<Eigen::Vector3d> pts = NoisySamples(0.2, 0.05, 7);
    BSplineFitConfig config;
    config.knots = knots;
    BSplineFitStats stats;
    const Status s = fitter.Fit(pts, config, curve.get(), &stats);
    ASSERT_TRUE(s.ok()) << s.message();
    int n = 0;
    ASSERT_TRUE(ResampleByArcLength(*curve, 1.0, {samples.get(), limits::kMaxSeamPathPoints}, &n).ok());
    double dmax = 0, dsum = 0, tmax = 0, tsum = 0, spacing_err = 0, chord_min = 1e9, chord_max = 0;
    for (int i = 0; i < n; ++i) {
      const PathSample& p = samples[i];
      double t;
      const double d = DistanceToS(p.position_mm, &t);
      dmax = std::max(dmax, d);
      dsum += d;
      const double ang = std::acos(std::min(1.0, p.tangent.dot(SDerivative(t).normalized()))) * 180 / M_PI;
      tmax = std::max(tmax, ang);
      tsum += ang;
      EXPECT_NEAR(p.tangent.norm(), 1.0, 1e-12);
      EXPECT_NEAR(p.s_mm, i * 1.0, 1e-9);
      if (i > 0) {
        spacing_err = std::max(spacing_err, std::abs(BSplineArcLength(*curve, samples[i - 1].u, p.u) - 1.0));
        const double chord = (p.position_mm - samples[i - 1].position_mm).norm();
        chord_min = std::min(chord_min, chord);
        chord_max = std::max(chord_max, chord);
      }
    }
    std::printf(
        "b-spline (%s knots): %d points -> %d control points, fit rms %.4f mm (noise 0.05 per axis); "
        "length %.4f mm (true %.4f); %d samples at 1 mm: distance to the true curve mean %.4f max %.4f mm, "
        "tangent error mean %.4f max %.4f deg, arc spacing error max %.2g mm, chords [%.6f, %.6f] mm\n",
        knots == BSplineFitConfig::Knots::kAveraged ? "averaged" : "uniform", stats.points,
        stats.control_points, stats.rms_mm, curve->length_mm, L, n, dsum / n, dmax, tsum / n, tmax,
        spacing_err, chord_min, chord_max);
    EXPECT_NEAR(curve->length_mm, L, 0.15);
    EXPECT_EQ(n, static_cast<int>(std::floor(curve->length_mm)) + 1);
    EXPECT_LT(dmax, 0.03);
    EXPECT_LT(tmax, 0.5);
    EXPECT_LT(spacing_err, 1e-6);
    EXPECT_GT(chord_min, 0.999);
    EXPECT_LE(chord_max, 1.0 + 1e-9);
    EXPECT_NEAR(stats.rms_mm, 0.05 * std::sqrt(2.0), 0.01);  // across the curve: 2 of the 3 noise axes
  }
}

TEST(SeamCurve, ReproducesAStraightLineAndBridgesAGapWithTheSmoothingTerm) {
  BSplineFitter fitter;
  ASSERT_TRUE(fitter.Configure(1000).ok());
  auto curve = std::make_unique<BSplineCurve>();
  std::vector<Eigen::Vector3d> line;
  const Eigen::Vector3d a(10, 20, 30), d = Eigen::Vector3d(1, 2, -0.5).normalized();
  for (int i = 0; i < 300; ++i) line.push_back(a + (0.3 * i + 0.01 * (i % 7)) * d);
  BSplineFitStats stats;
  ASSERT_TRUE(fitter.Fit(line, {}, curve.get(), &stats).ok());
  EXPECT_LT(stats.max_mm, 1e-6);
  for (double u = 0; u <= 1; u += 0.05) {
    const Eigen::Vector3d p = EvaluateBSpline(*curve, u) - a;
    EXPECT_LT((p - p.dot(d) * d).norm(), 1e-9);
    EXPECT_GT(BSplineTangent(*curve, u).dot(d), 1 - 1e-12);
  }
  EXPECT_NEAR(curve->length_mm, (line.back() - line.front()).norm(), 1e-6);
  // Two runs of points 60 mm apart along a circle of radius 100 mm: uniform knots put spans in the gap.
  std::vector<Eigen::Vector3d> gap;
  for (int i = 0; i <= 100; ++i) {
    const double phi = (i <= 50 ? i * 0.002 : 0.7 + (i - 50) * 0.002);
    gap.emplace_back(100 * std::cos(phi), 100 * std::sin(phi), 0);
  }
  BSplineFitConfig c;
  c.knots = BSplineFitConfig::Knots::kUniform;
  c.control_spacing_mm = 4;
  c.smoothing_mm = 0;
  c.parameter_corrections = 0;
  const Status s = fitter.Fit(gap, c, curve.get());
  EXPECT_EQ(s.code(), Code::kInvalidArgument);
  EXPECT_NE(std::string(s.message()).find("singular system"), std::string::npos) << s.message();
  c.smoothing_mm = 4;
  c.parameter_corrections = 2;
  ASSERT_TRUE(fitter.Fit(gap, c, curve.get(), &stats).ok());
  std::printf("b-spline across a 70 mm gap: fit max %.4f mm\n", stats.max_mm);
  EXPECT_LT(stats.max_mm, 0.1);
  // The bridge stays near the circle's chord-to-arc band (sagitta of 60 mm on r 100 is 4.5 mm).
  for (double u = 0; u <= 1; u += 0.01) {
    const Eigen::Vector3d p = EvaluateBSpline(*curve, u);
    EXPECT_TRUE(p.allFinite());
    EXPECT_LT(std::abs(std::hypot(p.x(), p.y()) - 100), 5.0);
  }
}

TEST(SeamCurve, DegenerateInputsFailClearly) {
  BSplineFitter fitter;
  auto curve = std::make_unique<BSplineCurve>();
  std::vector<Eigen::Vector3d> pts = {{0, 0, 0}, {1, 0, 0}, {2, 0, 0}};
  EXPECT_EQ(fitter.Fit(pts, {}, curve.get()).code(), Code::kFailedPrecondition);
  ASSERT_TRUE(fitter.Configure(10).ok());
  Status s = fitter.Fit(pts, {}, curve.get());
  EXPECT_EQ(s.code(), Code::kInvalidArgument);
  EXPECT_STREQ(s.message(), "b-spline fit: 3 points, need at least 4");
  pts.assign(5, Eigen::Vector3d(1, 2, 3));
  s = fitter.Fit(pts, {}, curve.get());
  EXPECT_STREQ(s.message(), "b-spline fit: the 5 points span 0 mm");
  pts[2].x() = NAN;
  EXPECT_STREQ(fitter.Fit(pts, {}, curve.get()).message(), "b-spline fit: point 2 not finite");
  pts.assign(11, Eigen::Vector3d::Zero());
  EXPECT_EQ(fitter.Fit(pts, {}, curve.get()).code(), Code::kResourceExhausted);
  BSplineFitConfig bad;
  bad.control_spacing_mm = 0;
  EXPECT_EQ(fitter.Fit(pts, bad, curve.get()).code(), Code::kOutOfRange);
  // Resampling: an empty curve, a bad spacing, too small an output.
  BSplineCurve* empty = curve.get();
  empty->count = 0;
  PathSample out[4];
  int n = -1;
  EXPECT_EQ(ResampleByArcLength(*empty, 1, out, &n).code(), Code::kInvalidArgument);
  std::vector<Eigen::Vector3d> line;
  for (int i = 0; i < 10; ++i) line.emplace_back(i, 0, 0);
  ASSERT_TRUE(fitter.Fit(line, {}, curve.get()).ok());
  EXPECT_EQ(ResampleByArcLength(*curve, 0, out, &n).code(), Code::kInvalidArgument);
  s = ResampleByArcLength(*curve, 1, out, &n);
  EXPECT_EQ(s.code(), Code::kResourceExhausted);
  EXPECT_STREQ(s.message(), "resample: a 9.0 mm curve at 1 mm needs more than 4 samples");
  EXPECT_EQ(n, 4);
}

}  // namespace
}  // namespace seamhead::test_seam_curve
