// Grid mesh: two triangles per valid cell, none across a depth jump, only used vertices, faces wound
// toward the camera, decimation, errors.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <vector>

#include "algo/mesh.h"
#include "synthetic_scene.h"

namespace seamhead::test_mesh {
namespace {

// A 40 x 30 x 25 mm block on a table, seen obliquely from about 400 mm.
test::Rendered BlockOnTable(int w, int h, const test::Camera& cam) {
  std::vector<test::Shape> shapes = {
      test::Shape::Plane({0, 0, 0}, {0, 0, 1}),
      test::Shape::Box({0, 0, 12.5}, Eigen::Matrix3d::Identity(), {20, 15, 12.5})};
  (void)w, (void)h;
  return test::Render(shapes, cam, {0.05, 0.0, 1});
}

Eigen::Vector3f V(const GridMesher& m, int i) {
  return Eigen::Vector3f(m.vertices() + 3 * i);
}

TEST(GridMesher, FullPlaneHasTwoTrianglesPerCell) {
  const int w = 64, h = 48;
  std::vector<float> xyz(3 * w * h);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      float* p = &xyz[3 * (y * w + x)];
      p[0] = 0.5f * x, p[1] = 0.5f * y, p[2] = 100.0f + 0.1f * x;
    }
  GridMesher mesh;
  ASSERT_TRUE(mesh.Configure(w, h).ok());
  ASSERT_TRUE(mesh.Build({xyz.data(), w, h}, MeshConfig{}).ok());
  EXPECT_EQ(mesh.face_count(), 2 * (w - 1) * (h - 1));
  EXPECT_EQ(mesh.vertex_count(), w * h);
  MeshConfig every3;
  every3.step = 3;
  every3.max_jump_mm = 5;
  ASSERT_TRUE(mesh.Build({xyz.data(), w, h}, every3).ok());
  EXPECT_EQ(mesh.face_count(), 2 * ((w - 1) / 3) * ((h - 1) / 3));
  EXPECT_EQ(mesh.vertex_count(), ((w - 1) / 3 + 1) * ((h - 1) / 3 + 1));
  for (int i = 0; i < mesh.vertex_count(); ++i) {
    const int pix = mesh.vertex_pixels()[i];
    EXPECT_EQ((pix % w) % 3, 0);
    EXPECT_EQ((pix / w) % 3, 0);
  }
}

TEST(GridMesher, NoFaceAcrossADepthJumpAndFacesTowardTheCamera) {
  const int w = 320, h = 256;
  const test::Camera cam = test::Camera::LookAt({-150, -250, 300}, {0, 0, 10}, w, h, 350);
  const test::Rendered r = BlockOnTable(w, h, cam);
  GridMesher mesh;
  ASSERT_TRUE(mesh.Configure(w, h).ok());
  MeshConfig cfg;
  cfg.max_jump_mm = 3.0f;
  cfg.has_viewpoint = true;
  cfg.viewpoint_mm = cam.centre.cast<float>();
  ASSERT_TRUE(mesh.Build({r.xyz.data(), w, h}, cfg).ok());
  ASSERT_GT(mesh.face_count(), 0);
  std::vector<int> used(mesh.vertex_count(), 0);
  int table_to_block = 0, worst_toward = 0;
  double max_jump = 0;
  for (int f = 0; f < mesh.face_count(); ++f) {
    const std::int32_t* t = mesh.faces() + 3 * f;
    const Eigen::Vector3f a = V(mesh, t[0]), b = V(mesh, t[1]), c = V(mesh, t[2]);
    for (int k = 0; k < 3; ++k) ++used[t[k]];
    const Eigen::Vector3f v = cfg.viewpoint_mm;
    auto range = [&](const Eigen::Vector3f& p) { return (p - v).norm(); };
    max_jump =
        std::max<double>(max_jump, std::max({std::fabs(range(a) - range(b)), std::fabs(range(b) - range(c)),
                                             std::fabs(range(a) - range(c))}));
    int shapes[3];
    for (int k = 0; k < 3; ++k) shapes[k] = r.shape[mesh.vertex_pixels()[t[k]]];
    // table (0) to the block's top (z = 25) would be a jump; the block's side faces meet the table.
    for (int k = 0; k < 3; ++k)
      if (shapes[k] != shapes[(k + 1) % 3] && std::fabs(V(mesh, t[k]).z() - V(mesh, t[(k + 1) % 3]).z()) > 5)
        ++table_to_block;
    if ((b - a).cross(c - a).dot(v - a) <= 0) ++worst_toward;
  }
  std::printf("mesh 320x256 block on table: %d vertices, %d faces, largest range step in a face %.2f mm\n",
              mesh.vertex_count(), mesh.face_count(), max_jump);
  EXPECT_LE(max_jump, cfg.max_jump_mm);
  EXPECT_EQ(table_to_block, 0);
  EXPECT_EQ(worst_toward, 0);
  for (int i = 0; i < mesh.vertex_count(); ++i) EXPECT_GT(used[i], 0) << i;
  // Without the jump test the block's silhouette would be bridged.
  cfg.max_jump_mm = 1000;
  ASSERT_TRUE(mesh.Build({r.xyz.data(), w, h}, cfg).ok());
  int bridged = 0;
  for (int f = 0; f < mesh.face_count(); ++f) {
    const std::int32_t* t = mesh.faces() + 3 * f;
    for (int k = 0; k < 3; ++k)
      if (std::fabs(V(mesh, t[k]).z() - V(mesh, t[(k + 1) % 3]).z()) > 5) ++bridged;
  }
  EXPECT_GT(bridged, 0);
}

TEST(GridMesher, InvalidCornersDropTheirCells) {
  const int w = 10, h = 10;
  std::vector<float> xyz(3 * w * h);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      float* p = &xyz[3 * (y * w + x)];
      p[0] = x, p[1] = y, p[2] = 0;
    }
  xyz[3 * (5 * w + 5) + 2] = std::nanf("");  // drops the 4 cells around (5, 5)
  GridMesher mesh;
  ASSERT_TRUE(mesh.Configure(w, h).ok());
  ASSERT_TRUE(mesh.Build({xyz.data(), w, h}, MeshConfig{}).ok());
  EXPECT_EQ(mesh.face_count(), 2 * (81 - 4));
  EXPECT_EQ(mesh.vertex_count(), 99);
}

TEST(GridMesher, FullSizeTimingAndErrors) {
  const int w = 1280, h = 1024;
  const test::Camera cam = test::Camera::LookAt({-150, -250, 300}, {0, 0, 10}, w, h, 1400);
  const test::Rendered r = BlockOnTable(w, h, cam);
  GridMesher mesh;
  EXPECT_EQ(mesh.Build({r.xyz.data(), w, h}, MeshConfig{}).code(), Code::kFailedPrecondition);
  ASSERT_TRUE(mesh.Configure(w, h).ok());
  double ms = 1e9;
  for (int rep = 0; rep < 3; ++rep) {  // best of 3: the machine is shared
    const auto t0 = std::chrono::steady_clock::now();
    ASSERT_TRUE(mesh.Build({r.xyz.data(), w, h}, MeshConfig{}).ok());
    ms = std::min(ms,
                  std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
  }
  std::printf("mesh 1280x1024 step 1: %.1f ms, %d vertices, %d faces\n", ms, mesh.vertex_count(),
              mesh.face_count());
  MeshConfig step2;
  step2.step = 2;
  step2.max_jump_mm = 4;
  const auto t1 = std::chrono::steady_clock::now();
  ASSERT_TRUE(mesh.Build({r.xyz.data(), w, h}, step2).ok());
  std::printf("mesh 1280x1024 step 2: %.1f ms, %d vertices, %d faces\n",
              std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t1).count(),
              mesh.vertex_count(), mesh.face_count());
  EXPECT_EQ(mesh.Build({r.xyz.data(), w, h - 1}, MeshConfig{}).code(), Code::kInvalidArgument);
  MeshConfig bad;
  bad.step = 0;
  EXPECT_EQ(mesh.Build({r.xyz.data(), w, h}, bad).code(), Code::kOutOfRange);
  bad = MeshConfig{};
  bad.max_jump_mm = -1;
  EXPECT_EQ(mesh.Build({r.xyz.data(), w, h}, bad).code(), Code::kOutOfRange);
}

}  // namespace
}  // namespace seamhead::test_mesh
