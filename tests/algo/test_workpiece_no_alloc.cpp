// The workpiece stages allocate nothing after Configure(): diffusion, mesh, segmentation with merging,
// primitive fits and the standalone fits are run on synthetic scans while every malloc / operator new
// of the process is counted (support/alloc_counter.cpp) and, where Eigen is built with
// EIGEN_RUNTIME_NO_MALLOC, Eigen's own heap use is forbidden too.
#include <gtest/gtest.h>

#include <Eigen/Core>
#include <vector>

#include "algo/diffusion.h"
#include "algo/fit_cylinder.h"
#include "algo/fit_plane.h"
#include "algo/fit_quadric.h"
#include "algo/mesh.h"
#include "algo/sssd.h"
#include "algo/workpiece_model.h"
#include "alloc_counter.h"
#include "synthetic_scene.h"

namespace seamhead {
namespace {

constexpr int kW = 1280, kH = 1024;

using test::ForbidEigenMalloc;

TEST(WorkpieceNoAlloc, RunAllocatesNothingAfterConfigure) {
  const test::Camera cam = test::Camera::LookAt({-150, -300, 420}, {0, 0, 40}, kW, kH, 1400);
  const Eigen::Matrix3d R = Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  const std::vector<test::Rendered> scans = {
      test::Render(
          {test::Shape::Plane({0, 0, 0}, {0, 0, 1}), test::Shape::Cylinder({0, 0, 40}, {1, 0, 0}, 40, 260),
           test::Shape::Cylinder({20, 0, 80}, {0, 0, 1}, 15, 80)},
          cam, {0.1, 0.005, 1}),
      test::Render({test::Shape::Plane({0, 0, 0}, {0, 0, 1}), test::Shape::Box({0, 0, 20}, R, {40, 30, 20}),
                    test::Shape::Ellipsoid({-90, 60, 0}, Eigen::Matrix3d::Identity(), {40, 30, 20})},
                   cam, {0.1, 0.005, 2})};
  std::vector<float> disparity(static_cast<std::size_t>(kW) * kH);
  for (std::size_t i = 0; i < disparity.size(); ++i)
    disparity[i] =
        std::isnan(scans[0].depth[i]) ? kInvalidDisparity : static_cast<float>(140000.0 / scans[0].depth[i]);

  WorkpieceConfig wc;
  wc.has_viewpoint = true;
  wc.viewpoint_mm = cam.centre;
  WorkpieceModel model;
  ASSERT_TRUE(model.Configure(kW, kH, wc).ok());
  DisparityDiffusion diffusion;
  ASSERT_TRUE(diffusion.Configure(kW, kH).ok());
  DiffusionConfig dc;
  dc.enabled = true;
  GridMesher mesher;
  ASSERT_TRUE(mesher.Configure(kW, kH).ok());
  std::vector<Eigen::Vector3d> pts, normals;
  for (int i = 0; i < 2000; ++i) {
    const double a = i * 0.001, t = (i % 37) - 18.0;
    pts.emplace_back(t, 20 * std::cos(a), 20 * std::sin(a) + 0.01 * (i % 7));
    normals.emplace_back(0, std::cos(a), std::sin(a));
  }
  // Warm up (first calls may touch lazily initialised runtime state), then count.
  ASSERT_TRUE(model.Run({scans[0].xyz.data(), kW, kH}).ok());
  int primitives = 0, faces = 0;
  bool ok = true;
  const std::size_t before = test::AllocationCount();
  ForbidEigenMalloc(true);
  for (int round = 0; round < 2; ++round) {
    for (const test::Rendered& r : scans) {
      ok = ok && model.Run({r.xyz.data(), kW, kH}).ok();
      primitives += static_cast<int>(model.primitives().size());
      ok = ok && mesher.Build({r.xyz.data(), kW, kH}, MeshConfig{}).ok();
      faces += mesher.face_count();
    }
    ok = ok && diffusion.Apply({disparity.data(), kW, kH, kW}, dc).ok();
    ok = ok && FitPlane(pts).ok() == true;  // may fail or not; must not allocate either way
    ok = ok && FitCylinder(pts, normals).ok();
    (void)FitQuadric(pts).ok();
    (void)FitCylinder(std::span<const Eigen::Vector3d>(pts.data(), 3), normals).ok();  // an error path
  }
  ForbidEigenMalloc(false);
  const std::size_t allocations = test::AllocationCount() - before;
  EXPECT_TRUE(ok);
  EXPECT_GT(primitives, 8);
  EXPECT_GT(faces, 0);
  EXPECT_EQ(allocations, 0u);
  std::printf("4 workpiece runs, 4 meshes, 2 diffusions, fits: %zu allocations, %d primitives\n", allocations,
              primitives);
}

}  // namespace
}  // namespace seamhead
