// Range segmentation of synthetic scans (1280x1024, 0.1 mm noise along the ray, 0.5 % outliers):
// a pipe lying on a table is two regions, the pipe ONE cylinder region; a block on a table is four
// planes. Each region must cover its true surface and little else.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <vector>

#include "algo/segmentation.h"
#include "synthetic_scene.h"

namespace seamhead::test_segmentation {
namespace {

constexpr int kW = 1280, kH = 1024;
constexpr double kDeg = 3.14159265358979323846 / 180;

double AngleDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::acos(std::min(1.0, std::fabs(a.normalized().dot(b.normalized())))) / kDeg;
}

struct Overlap {
  int region_pixels = 0, shape_pixels = 0, both = 0;
  double purity() const { return region_pixels ? double(both) / region_pixels : 0; }
  double coverage() const { return shape_pixels ? double(both) / shape_pixels : 0; }
};

// The region that covers most of true shape k, and how well.
Overlap BestRegion(const Segmenter& seg, const test::Rendered& r, int shape, int* label) {
  std::vector<int> hits(seg.region_count() + 1, 0);
  int shape_pixels = 0;
  const ImageView<const std::int32_t> L = seg.labels();
  for (int y = 0; y < kH; ++y)
    for (int x = 0; x < kW; ++x)
      if (r.shape[static_cast<std::size_t>(y) * kW + x] == shape) {
        ++shape_pixels;
        ++hits[L.at(x, y)];
      }
  int best = 1;
  for (int l = 1; l <= seg.region_count(); ++l)
    if (hits[l] > hits[best]) best = l;
  *label = best;
  Overlap o;
  o.shape_pixels = shape_pixels;
  o.both = hits[best];
  o.region_pixels = seg.region(best - 1).pixels;
  return o;
}

double RunTimed(Segmenter* seg, const test::Rendered& r, SegmentationStats* st) {
  double best = 1e9;
  for (int rep = 0; rep < 2; ++rep) {
    const auto t0 = std::chrono::steady_clock::now();
    EXPECT_TRUE(seg->Run({r.xyz.data(), kW, kH}, st).ok());
    best = std::min(best,
                    std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
  }
  return best;
}

void Print(const char* name, const Segmenter& seg, const SegmentationStats& st, double ms) {
  std::printf(
      "%s: %.1f ms; %d cells (%d with normal), %d seeds, %d patches (%d small dropped), %d plane + %d "
      "cylinder merges (%d trials), %d regions, %d px labelled\n",
      name, ms, st.cells, st.cells_with_normal, st.seeds, st.patches, st.dropped_small, st.plane_merges,
      st.cylinder_merges, st.cylinder_trials, st.regions, st.labelled_pixels);
  for (int i = 0; i < seg.region_count(); ++i) {
    const Segment& s = seg.region(i);
    const char* kind = s.surface == Segment::Surface::kPlane      ? "plane"
                       : s.surface == Segment::Surface::kCylinder ? "cylinder"
                       : s.surface == Segment::Surface::kQuadric  ? "quadric"
                                                                  : "curved";
    std::printf("  region %d: %s, %d px, %d cells, %d patches, plane rms %.3f mm, n (%.3f %.3f %.3f)",
                s.label, kind, s.pixels, s.cells, s.patches, s.plane_rms_mm, s.normal.x(), s.normal.y(),
                s.normal.z());
    if (s.surface == Segment::Surface::kCylinder)
      std::printf(", r %.3f mm, axis (%.4f %.4f %.4f), rms %.3f mm", s.radius_mm, s.axis_dir.x(),
                  s.axis_dir.y(), s.axis_dir.z(), s.cylinder_rms_mm);
    std::printf("\n");
  }
}

TEST(Segmentation, PipeOnTableIsTwoRegionsWithThePipeAsOneCylinder) {
  const test::Camera cam = test::Camera::LookAt({40, -260, 430}, {0, 0, 20}, kW, kH, 1400);
  const std::vector<test::Shape> shapes = {test::Shape::Plane({0, 0, 0}, {0, 0, 1}),
                                           test::Shape::Cylinder({0, 0, 25}, {1, 0.2, 0}, 25, 160)};
  const test::Rendered r = test::Render(shapes, cam, {0.1, 0.005, 3});
  Segmenter seg;
  ASSERT_TRUE(seg.Configure(kW, kH, SegmentationConfig{}).ok());
  SegmentationStats st;
  const double ms = RunTimed(&seg, r, &st);
  Print("pipe on table", seg, st, ms);
  ASSERT_EQ(seg.region_count(), 2);
  int pipe = 0, table = 0;
  const Overlap op = BestRegion(seg, r, 1, &pipe), ot = BestRegion(seg, r, 0, &table);
  std::printf("  pipe: purity %.4f coverage %.4f; table: purity %.4f coverage %.4f\n", op.purity(),
              op.coverage(), ot.purity(), ot.coverage());
  ASSERT_NE(pipe, table);
  const Segment& P = seg.region(pipe - 1);
  ASSERT_EQ(P.surface, Segment::Surface::kCylinder);
  EXPECT_GT(P.patches, 1);  // grown as strips, merged into one
  EXPECT_NEAR(P.radius_mm, 25.0, 0.3);
  EXPECT_LT(AngleDeg(P.axis_dir, Eigen::Vector3d(1, 0.2, 0)), 0.5);
  EXPECT_GT(op.purity(), 0.99);
  EXPECT_GT(op.coverage(), 0.95);
  const Segment& T = seg.region(table - 1);
  EXPECT_EQ(T.surface, Segment::Surface::kPlane);
  EXPECT_LT(AngleDeg(T.normal, Eigen::Vector3d::UnitZ()), 0.1);
  EXPECT_GT(ot.purity(), 0.99);
  EXPECT_GT(ot.coverage(), 0.97);
}

TEST(Segmentation, BlockOnTableIsFourPlanes) {
  const test::Camera cam = test::Camera::LookAt({-230, -280, 380}, {0, 0, 20}, kW, kH, 1400);
  const Eigen::Matrix3d R = Eigen::AngleAxisd(25 * kDeg, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  const std::vector<test::Shape> shapes = {test::Shape::Plane({0, 0, 0}, {0, 0, 1}),
                                           test::Shape::Box({0, 0, 20}, R, {40, 30, 20})};
  const test::Rendered r = test::Render(shapes, cam, {0.1, 0.005, 4});
  Segmenter seg;
  ASSERT_TRUE(seg.Configure(kW, kH, SegmentationConfig{}).ok());
  SegmentationStats st;
  const double ms = RunTimed(&seg, r, &st);
  Print("block on table", seg, st, ms);
  ASSERT_EQ(seg.region_count(), 4);
  // Split the box's pixels by face: the true normal of each face pixel.
  test::Rendered faces = r;
  for (std::size_t i = 0; i < faces.shape.size(); ++i) {
    if (faces.shape[i] != 1) continue;
    const Eigen::Vector3d p(r.xyz[3 * i], r.xyz[3 * i + 1], r.xyz[3 * i + 2]);
    const Eigen::Vector3d q = R.transpose() * (p - Eigen::Vector3d(0, 0, 20));
    const Eigen::Vector3d rel = q.cwiseQuotient(Eigen::Vector3d(40, 30, 20)).cwiseAbs();
    int k = 0;
    rel.maxCoeff(&k);
    faces.shape[i] = 1 + k;  // 1: +-x face, 2: +-y face, 3: top
  }
  int labels[4];
  for (int s = 0; s < 4; ++s) {
    const Overlap o = BestRegion(seg, faces, s, &labels[s]);
    std::printf("  surface %d -> region %d: purity %.4f coverage %.4f (%d px)\n", s, labels[s], o.purity(),
                o.coverage(), o.shape_pixels);
    EXPECT_GT(o.purity(), 0.99);
    EXPECT_GT(o.coverage(), 0.95);
    EXPECT_EQ(seg.region(labels[s] - 1).surface, Segment::Surface::kPlane);
  }
  for (int a = 0; a < 4; ++a)
    for (int b = a + 1; b < 4; ++b) EXPECT_NE(labels[a], labels[b]);
}

TEST(Segmentation, DomeOnTableIsOneQuadricRegion) {
  const test::Camera cam = test::Camera::LookAt({-100, -260, 400}, {0, 0, 10}, kW, kH, 1400);
  const Eigen::Matrix3d R = Eigen::AngleAxisd(30 * kDeg, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  const std::vector<test::Shape> shapes = {test::Shape::Plane({0, 0, 0}, {0, 0, 1}),
                                           test::Shape::Ellipsoid({0, 0, 0}, R, {70, 50, 30})};
  const test::Rendered r = test::Render(shapes, cam, {0.1, 0.005, 8});
  Segmenter seg;
  ASSERT_TRUE(seg.Configure(kW, kH, SegmentationConfig{}).ok());
  SegmentationStats st;
  const double ms = RunTimed(&seg, r, &st);
  Print("dome on table", seg, st, ms);
  int dome = 0;
  const Overlap o = BestRegion(seg, r, 1, &dome);
  std::printf("  dome: purity %.4f coverage %.4f, %d quadric merges of %d trials\n", o.purity(), o.coverage(),
              st.quadric_merges, st.quadric_trials);
  ASSERT_EQ(seg.region(dome - 1).surface, Segment::Surface::kQuadric);
  EXPECT_GT(o.purity(), 0.99);
  EXPECT_GT(o.coverage(), 0.9);
  EXPECT_EQ(seg.region_count(), 2);
}

TEST(Segmentation, BentSheetIsTwoPlanesNotOneQuadric) {
  // Two half-planes meeting along the y axis at 160 deg (a fold), seen from above.
  const test::Camera cam = test::Camera::LookAt({30, -200, 400}, {0, 0, 0}, kW, kH, 1400);
  const double a = 10 * kDeg;
  test::Shape left = test::Shape::Plane({0, 0, 0}, {std::sin(a), 0, std::cos(a)});
  test::Shape right = test::Shape::Plane({0, 0, 0}, {-std::sin(a), 0, std::cos(a)});
  left.u = Eigen::Vector3d(std::cos(a), 0, -std::sin(a)), left.v = Eigen::Vector3d::UnitY();
  right.u = Eigen::Vector3d(std::cos(a), 0, std::sin(a)), right.v = Eigen::Vector3d::UnitY();
  left.bounded = right.bounded = true;
  left.point = Eigen::Vector3d(-std::cos(a), 0, std::sin(a)) * 150;
  right.point = Eigen::Vector3d(std::cos(a), 0, std::sin(a)) * 150;
  left.half = right.half = Eigen::Vector3d(150, 400, 0);
  const test::Rendered r = test::Render({left, right}, cam, {0.1, 0.005, 9});
  Segmenter seg;
  ASSERT_TRUE(seg.Configure(kW, kH, SegmentationConfig{}).ok());
  SegmentationStats st;
  const double ms = RunTimed(&seg, r, &st);
  Print("bent sheet", seg, st, ms);
  ASSERT_EQ(seg.region_count(), 2);
  for (int i = 0; i < 2; ++i) EXPECT_EQ(seg.region(i).surface, Segment::Surface::kPlane);
}

TEST(Segmentation, ErrorsAndConfiguration) {
  Segmenter seg;
  std::vector<float> xyz(3 * 16 * 16, 0.0f);
  EXPECT_EQ(seg.Run({xyz.data(), 16, 16}).code(), Code::kFailedPrecondition);
  SegmentationConfig c;
  c.step = 0;
  EXPECT_EQ(seg.Configure(16, 16, c).code(), Code::kOutOfRange);
  c = SegmentationConfig{};
  ASSERT_TRUE(seg.Configure(16, 16, c).ok());
  EXPECT_EQ(seg.Run({xyz.data(), 16, 15}).code(), Code::kInvalidArgument);
  // All points NaN: no region, no error.
  std::vector<float> nan(3 * 16 * 16, std::nanf(""));
  ASSERT_TRUE(seg.Run({nan.data(), 16, 16}).ok());
  EXPECT_EQ(seg.region_count(), 0);
}

}  // namespace
}  // namespace seamhead::test_segmentation
