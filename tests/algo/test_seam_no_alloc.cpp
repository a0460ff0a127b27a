// The seam stages allocate nothing after Configure(): 2-D detection on 1280x1024 images (bottom-hat,
// Canny, closing, tracing, splines), stereo matching, triangulation, the surface check, B-spline fits and
// resampling, plane and cylinder intersections and the taught-seam offset, every malloc / operator new
// counted (support/alloc_counter.cpp) and, with EIGEN_RUNTIME_NO_MALLOC, Eigen's heap forbidden.
// Its own binary (the counting allocator replaces the global one).
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <cstdio>
#include <limits>
#include <memory>
#include <vector>

#include "algo/bspline.h"
#include "algo/random.h"
#include "algo/seam_features.h"
#include "algo/seam_intersect.h"
#include "algo/seam_offset.h"
#include "algo/seam_stereo.h"
#include "alloc_counter.h"

namespace seamhead {
namespace {

constexpr int kW = 1280, kH = 1024;

using test::ForbidEigenMalloc;

// A vertical S-shaped dark gap, shifted by `shift` px (the right image), on a noisy texture.
std::vector<std::uint8_t> Image(double shift, std::uint32_t seed) {
  std::vector<std::uint8_t> px(static_cast<std::size_t>(kW) * kH);
  Lcg rng(seed);
  for (int y = 0; y < kH; ++y) {
    const double c = 640 - shift + 100 * std::sin(2 * M_PI * y / 900.0);
    for (int x = 0; x < kW; ++x) {
      const double v =
          std::abs(x - c) < 2.5 ? 35 : 150 + 15 * std::sin(0.3 * x + 0.2 * y) + 5 * rng.Gaussian();
      px[static_cast<std::size_t>(y) * kW + x] = static_cast<std::uint8_t>(std::clamp(v, 0.0, 255.0));
    }
  }
  return px;
}

TEST(SeamNoAlloc, EveryStageAllocatesNothingAfterConfigure) {
  const std::vector<std::uint8_t> left = Image(0, 1), right = Image(280, 2), empty = Image(1e6, 3);
  SeamDetector2D detector;
  ASSERT_TRUE(detector.Configure(kW, kH, SeamFeatureConfig{}).ok());
  SeamPieces2D lp, rp;
  ASSERT_TRUE(lp.Configure().ok());
  ASSERT_TRUE(rp.Configure().ok());
  SeamMatches matches;
  SeamPoints3D points;
  ASSERT_TRUE(matches.Configure(limits::kMaxSeamPoints).ok());
  ASSERT_TRUE(points.Configure(limits::kMaxSeamPoints).ok());
  Eigen::Matrix4d Q = Eigen::Matrix4d::Zero();
  Q << 1, 0, 0, -640, 0, 1, 0, -512, 0, 0, 0, 1400, 0, 0, 0.01, 0;
  std::vector<float> grid(static_cast<std::size_t>(kW) * kH * 3);
  for (int y = 0; y < kH; ++y)
    for (int x = 0; x < kW; ++x) {
      float* g = &grid[3 * (static_cast<std::size_t>(y) * kW + x)];
      g[0] = static_cast<float>((x - 640) * 0.357);
      g[1] = static_cast<float>((y - 512) * 0.357);
      g[2] = (x + y) % 13 == 0 ? std::numeric_limits<float>::quiet_NaN() : 500.0f;
    }
  BSplineFitter fitter;
  ASSERT_TRUE(fitter.Configure(limits::kMaxSeamPoints).ok());
  auto curve = std::make_unique<BSplineCurve>();
  auto path = std::make_unique<PathSample[]>(limits::kMaxSeamPathPoints);
  auto taught = std::make_unique<Eigen::Vector3d[]>(limits::kMaxSeamPathPoints);
  auto moved = std::make_unique<Eigen::Vector3d[]>(limits::kMaxSeamPathPoints);
  SeamOffsetEstimator offset;
  ASSERT_TRUE(offset.Configure(limits::kMaxSeamPathPoints).ok());
  IntersectionCurve inter;
  ASSERT_TRUE(inter.Configure(limits::kMaxSeamPathPoints).ok());
  Primitive floor, wall, header, branch;
  floor.normal = Eigen::Vector3d::UnitZ();
  wall.normal = Eigen::Vector3d::UnitX();
  header.type = branch.type = Primitive::Type::kCylinder;
  header.axis_dir = Eigen::Vector3d::UnitX();
  header.radius_mm = 60;
  branch.axis_point_mm = Eigen::Vector3d(0, 0, 100);
  branch.radius_mm = 35;
  std::vector<Eigen::Vector3d> near_a(200, Eigen::Vector3d::Zero()), near_b(200, Eigen::Vector3d::Zero());
  const NearBothPointSets near{near_a, near_b, 1e6};

  bool ok = true;
  int seam_points = 0, path_points = 0;
  auto run = [&] {
    ok = ok && detector.Detect({left.data(), kW, kH, kW}, &lp).ok();
    ok = ok && detector.Detect({right.data(), kW, kH, kW}, &rp).ok();
    ok = ok && MatchSeamPieces(lp, rp, SeamStereoConfig{}, &matches).ok();
    ok = ok && TriangulateSeam(matches, Q, Eigen::Matrix4d::Identity(), &points).ok();
    ok = ok && CheckSeamAgainstSurface({grid.data(), kW, kH}, {}, &points).ok();
    seam_points += points.size();
    ok = ok && detector.Detect({empty.data(), kW, kH, kW}, &lp).ok() && lp.pieces().empty();
    // The curve through the 3-D points, resampled at 1 mm, and its offset from a moved copy.
    const int n = points.size();
    Eigen::Vector3d* xyz = moved.get();
    for (int i = 0; i < n && i < limits::kMaxSeamPathPoints; ++i) xyz[i] = points.all()[i].position_mm;
    ok = ok &&
         fitter.Fit({xyz, static_cast<std::size_t>(std::min(n, limits::kMaxSeamPathPoints))}, {}, curve.get())
             .ok();
    int m = 0;
    ok = ok && ResampleByArcLength(*curve, 1.0, {path.get(), limits::kMaxSeamPathPoints}, &m).ok();
    path_points += m;
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.translation() = Eigen::Vector3d(1, 0.5, 0);
    for (int i = 0; i < m; ++i) {
      taught[i] = path[i].position_mm;
      moved[i] = T * path[i].position_mm;
    }
    ok = ok && offset
                   .Estimate({taught.get(), static_cast<std::size_t>(m)},
                             {moved.get(), static_cast<std::size_t>(m)})
                   .ok();
    (void)offset.Estimate({taught.get(), 2}, {moved.get(), 2}).ok();  // an error path
    ok = ok && IntersectPlanesInBox(floor, wall, Box3{{-50, -50, -50}, {50, 50, 50}}, {}, {}, &inter).ok();
    ok = ok && IntersectCylindersInBox(header, branch, Box3{{-99, -99, 0}, {99, 99, 99}}, near.predicate(),
                                       {}, &inter)
                   .ok();
    (void)IntersectPlanesInBox(floor, floor, Box3{{-50, -50, -50}, {50, 50, 50}}, {}, {}, &inter)
        .ok();  // error
  };
  run();  // warm-up
  ASSERT_TRUE(ok);
  seam_points = path_points = 0;
  const std::size_t before = test::AllocationCount();
  ForbidEigenMalloc(true);
  for (int round = 0; round < 2; ++round) run();
  ForbidEigenMalloc(false);
  const std::size_t allocations = test::AllocationCount() - before;
  EXPECT_TRUE(ok);
  EXPECT_GT(seam_points, 1500);
  EXPECT_GT(path_points, 200);
  EXPECT_EQ(allocations, 0u);
  std::printf("2 rounds of every seam stage: %zu allocations, %d seam points, %d path points\n", allocations,
              seam_points, path_points);
}

}  // namespace
}  // namespace seamhead
