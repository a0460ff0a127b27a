// Workpiece model on synthetic scans (1280x1024, 0.1 mm noise along the ray, 0.5 % outliers): a plate
// on a table gives the plate's plane with its rectangle; a saddle joint (a small pipe standing on a
// larger one lying on the table) gives each pipe as one cylinder with radius, axis and visible length.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <vector>

#include "algo/fit_quadric.h"
#include "algo/workpiece_model.h"
#include "synthetic_scene.h"

namespace seamhead::test_workpiece_model {
namespace {

constexpr int kW = 1280, kH = 1024;
constexpr double kDeg = 3.14159265358979323846 / 180;

double AngleDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::acos(std::min(1.0, std::fabs(a.normalized().dot(b.normalized())))) / kDeg;
}

double RunTimed(WorkpieceModel* model, const test::Rendered& r, WorkpieceStats* st) {
  double best = 1e9;
  for (int rep = 0; rep < 2; ++rep) {
    const auto t0 = std::chrono::steady_clock::now();
    const Status s = model->Run({r.xyz.data(), kW, kH}, st);
    EXPECT_TRUE(s.ok()) << s.message();
    best = std::min(best,
                    std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
  }
  return best;
}

void Print(const char* name, const WorkpieceModel& m, const WorkpieceStats& st, double ms) {
  std::printf("%s: %.1f ms, %d regions -> %d planes, %d cylinders, %d quadrics, %d unfitted\n", name, ms,
              st.segmentation.regions, st.planes, st.cylinders, st.quadrics, st.unfitted);
  for (const Primitive& p : m.primitives()) {
    std::printf("  region %d %s: %d px, %d inliers, rms %.3f mm (plane %.3f)", p.region, TypeName(p.type),
                p.points, p.inliers, p.rms_mm, p.plane_rms_mm);
    if (p.type == Primitive::Type::kPlane)
      std::printf(", n (%.4f %.4f %.4f), extent %.2f x %.2f mm", p.normal.x(), p.normal.y(), p.normal.z(),
                  p.extent_mm[0], p.extent_mm[1]);
    if (p.type == Primitive::Type::kCylinder)
      std::printf(", r %.3f mm, axis (%.4f %.4f %.4f), length %.2f mm", p.radius_mm, p.axis_dir.x(),
                  p.axis_dir.y(), p.axis_dir.z(), p.length_mm);
    std::printf("\n");
  }
}

WorkpieceConfig Config(const test::Camera& cam) {
  WorkpieceConfig c;
  c.has_viewpoint = true;
  c.viewpoint_mm = cam.centre;
  return c;
}

TEST(WorkpieceModel, PlateOnTableGivesPlaneWithItsRectangle) {
  const test::Camera cam = test::Camera::LookAt({-120, -330, 420}, {0, 0, 0}, kW, kH, 1400);
  const Eigen::Matrix3d R = Eigen::AngleAxisd(20 * kDeg, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  const Eigen::Vector3d centre(10, -5, 2.5);
  const std::vector<test::Shape> shapes = {test::Shape::Plane({0, 0, 0}, {0, 0, 1}),
                                           test::Shape::Box(centre, R, {75, 50, 2.5})};
  const test::Rendered r = test::Render(shapes, cam, {0.1, 0.005, 5});
  WorkpieceModel model;
  ASSERT_TRUE(model.Configure(kW, kH, Config(cam)).ok());
  WorkpieceStats st;
  const double ms = RunTimed(&model, r, &st);
  Print("plate on table", model, st, ms);
  const Primitive* top = nullptr;
  for (const Primitive& p : model.primitives())
    if (p.type == Primitive::Type::kPlane && std::fabs(p.point_mm.z() - 5.0) < 0.5 &&
        AngleDeg(p.normal, {0, 0, 1}) < 1)
      top = &p;
  ASSERT_NE(top, nullptr);
  const double normal_deg = AngleDeg(top->normal, {0, 0, 1});
  EXPECT_GT(top->normal.z(), 0);  // toward the camera
  ASSERT_TRUE(top->has_extent);
  // Corners of the true top face, matched to the nearest fitted corner.
  double corner_err = 0;
  for (int k = 0; k < 4; ++k) {
    const Eigen::Vector3d t = centre + R * Eigen::Vector3d((k & 1 ? 75 : -75), (k & 2 ? 50 : -50), 2.5);
    double best = std::numeric_limits<double>::infinity();
    for (const Eigen::Vector3d& c : top->corners_mm) best = std::min(best, (c - t).norm());
    corner_err = std::max(corner_err, best);
  }
  const double edge_err = 0.5 * (std::fabs(top->extent_mm[0] - 150) + std::fabs(top->extent_mm[1] - 100));
  std::printf(
      "  plate top: normal %.4f deg, extent %.3f x %.3f mm (true 150 x 100), mean edge error %.3f mm, "
      "worst corner %.3f mm, rms %.3f mm\n",
      normal_deg, top->extent_mm[0], top->extent_mm[1], edge_err, corner_err, top->rms_mm);
  EXPECT_LT(normal_deg, 0.05);
  EXPECT_LT(edge_err, 0.75);
  EXPECT_LT(corner_err, 1.0);
  EXPECT_GT(top->rms_mm, 0.05);  // 0.1 mm along rays 20-40 deg off the normal
  EXPECT_LT(top->rms_mm, 0.1);
}

// Visible extent of shape k's pixels along `axis` (noise-free hits), optionally excluding a cap.
double VisibleLength(const test::Rendered& r, const test::Camera& cam, int k, const Eigen::Vector3d& axis,
                     const Eigen::Vector3d& on_axis, double radius) {
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  for (int y = 0; y < kH; ++y)
    for (int x = 0; x < kW; ++x) {
      const std::size_t i = static_cast<std::size_t>(y) * kW + x;
      if (r.shape[i] != k) continue;
      const Eigen::Vector3d d = cam.Ray(x, y);
      const Eigen::Vector3d p = cam.centre + d * (r.depth[i] / d.dot(cam.world_from_cam.col(2)));
      const Eigen::Vector3d q = p - on_axis;
      if (std::fabs((q - q.dot(axis) * axis).norm() - radius) > 1e-3) continue;  // a cap
      lo = std::min(lo, q.dot(axis));
      hi = std::max(hi, q.dot(axis));
    }
  return hi - lo;
}

TEST(WorkpieceModel, SaddleJointGivesEachPipeAsOneCylinder) {
  const test::Camera cam = test::Camera::LookAt({-150, -300, 420}, {0, 0, 40}, kW, kH, 1400);
  const std::vector<test::Shape> shapes = {test::Shape::Plane({0, 0, 0}, {0, 0, 1}),
                                           test::Shape::Cylinder({0, 0, 40}, {1, 0, 0}, 40, 260),
                                           test::Shape::Cylinder({20, 0, 80}, {0, 0, 1}, 15, 80)};
  const test::Rendered r = test::Render(shapes, cam, {0.1, 0.005, 6});
  WorkpieceModel model;
  ASSERT_TRUE(model.Configure(kW, kH, Config(cam)).ok());
  WorkpieceStats st;
  const double ms = RunTimed(&model, r, &st);
  Print("saddle", model, st, ms);
  struct Pipe {
    double r;
    Eigen::Vector3d axis, point;
    int shape;
  };
  for (const Pipe& pipe : {Pipe{40, {1, 0, 0}, {0, 0, 40}, 1}, Pipe{15, {0, 0, 1}, {20, 0, 80}, 2}}) {
    int found = 0;
    const Primitive* c = nullptr;
    for (const Primitive& p : model.primitives())
      if (p.type == Primitive::Type::kCylinder && std::fabs(p.radius_mm - pipe.r) < 3) ++found, c = &p;
    ASSERT_EQ(found, 1) << "pipe r " << pipe.r;
    const double truth_len = VisibleLength(r, cam, pipe.shape, pipe.axis, pipe.point, pipe.r);
    const Eigen::Vector3d q = c->axis_point_mm - pipe.point;
    const double axis_off = (q - q.dot(pipe.axis) * pipe.axis).norm();
    std::printf(
        "  pipe r %.0f: radius %+.3f mm, axis %.4f deg, axis offset %.3f mm, length %.2f mm (visible %.2f)\n",
        pipe.r, c->radius_mm - pipe.r, AngleDeg(c->axis_dir, pipe.axis), axis_off, c->length_mm, truth_len);
    EXPECT_NEAR(c->radius_mm, pipe.r, 0.3);
    EXPECT_LT(AngleDeg(c->axis_dir, pipe.axis), 0.2);
    EXPECT_LT(axis_off, 0.3);
    EXPECT_NEAR(c->length_mm, truth_len, 1.0);
  }
}

TEST(WorkpieceModel, DomeGivesAQuadricOnItsTrueSurface) {
  const test::Camera cam = test::Camera::LookAt({-100, -260, 400}, {0, 0, 10}, kW, kH, 1400);
  const Eigen::Matrix3d R = Eigen::AngleAxisd(30 * kDeg, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  const Eigen::Vector3d semi(70, 50, 30);
  const std::vector<test::Shape> shapes = {test::Shape::Plane({0, 0, 0}, {0, 0, 1}),
                                           test::Shape::Ellipsoid({0, 0, 0}, R, semi)};
  const test::Rendered r = test::Render(shapes, cam, {0.1, 0.005, 8});
  WorkpieceModel model;
  ASSERT_TRUE(model.Configure(kW, kH, Config(cam)).ok());
  WorkpieceStats st;
  const double ms = RunTimed(&model, r, &st);
  Print("dome", model, st, ms);
  ASSERT_EQ(st.quadrics, 1);
  const Primitive* q = nullptr;
  for (const Primitive& p : model.primitives())
    if (p.type == Primitive::Type::kQuadric) q = &p;
  ASSERT_NE(q, nullptr);
  // Noise-free dome points against the fitted quadric (Sampson distance).
  QuadricFit f;
  for (int k = 0; k < 10; ++k) f.q[k] = q->quadric[k];
  double s2 = 0, worst = 0;
  int n = 0;
  for (int y = 0; y < kH; y += 3)
    for (int x = 0; x < kW; x += 3) {
      const std::size_t i = static_cast<std::size_t>(y) * kW + x;
      if (r.shape[i] != 1) continue;
      const Eigen::Vector3d d = cam.Ray(x, y);
      const Eigen::Vector3d p = cam.centre + d * (r.depth[i] / d.dot(cam.world_from_cam.col(2)));
      if (p.z() < 3) continue;  // the steep foot, seen at grazing angles
      const double e = f.SampsonDistance(p);
      s2 += e * e, worst = std::max(worst, e), ++n;
    }
  std::printf(
      "  dome quadric: rms %.3f mm over its inliers; true surface off by rms %.3f / max %.3f mm (%d "
      "points)\n",
      q->rms_mm, std::sqrt(s2 / n), worst, n);
  EXPECT_LT(q->rms_mm, 0.12);
  EXPECT_LT(std::sqrt(s2 / n), 0.05);
  EXPECT_LT(worst, 0.3);
}

TEST(WorkpieceModel, ErrorsAndConfiguration) {
  WorkpieceModel model;
  std::vector<float> xyz(3 * 32 * 32, std::nanf(""));
  EXPECT_EQ(model.Run({xyz.data(), 32, 32}).code(), Code::kFailedPrecondition);
  WorkpieceConfig c;
  c.max_fit_points = 10;
  EXPECT_EQ(model.Configure(32, 32, c).code(), Code::kOutOfRange);
  c = WorkpieceConfig{};
  ASSERT_TRUE(model.Configure(32, 32, c).ok());
  ASSERT_TRUE(model.Run({xyz.data(), 32, 32}).ok());
  EXPECT_EQ(model.primitives().size(), 0u);
}

}  // namespace
}  // namespace seamhead::test_workpiece_model
