// Click-to-measure corners (algo/corner_measure.h) on synthetic images: polygons rendered with 8x8
// supersampling at known subpixel vertices, blurred (sigma 0.8 px) and noisy (1.5 DN); the in-house Förstner
// refinement against cv::cornerSubPix from the same start point and against the truth; the edge-line
// refinement against the truth on acute and obtuse corners, alone and in stereo, and its fallback to
// Förstner's estimate; matching along the row of a shifted pair; the triangulation's covariance against a
// numerical Jacobian; distance and plane; refusals. With SEAMHEAD_CORNER_FIXTURE (corner_measure_tests):
// only the simulated fixture's visible vertices clicked and measured through the recovered calibration,
// every one of them (Förstner's point estimate alone printed for comparison).
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <array>
#include <cmath>
#include <cstdio>
#include <vector>

#include "algo/core/image.h"
#include "algo/corner_measure.h"
#include "algo/random.h"
#ifndef SEAMHEAD_CORNER_FIXTURE
#include <opencv2/imgproc.hpp>
#else
#include <Eigen/Geometry>
#include <cstdlib>
#include <filesystem>
#include <string>

#include "firmware/config/config_files.h"
#include "firmware/targets/sim/sim_files.h"
#include "firmware/targets/sim/sim_target.h"
#include "alloc_counter.h"
#endif

namespace seamhead::test_corner_measure {
namespace {

#ifndef SEAMHEAD_CORNER_FIXTURE

constexpr int kW = 320, kH = 240;

struct Polygon {
  std::vector<Eigen::Vector2d> v;  // convex, px (origin at the top-left pixel's centre)
  double level = 190;
};

struct Synthetic {
  cv::Mat mat;
  Gray8 view() const { return {mat.ptr<std::uint8_t>(0), mat.cols, mat.rows, static_cast<int>(mat.step)}; }
};

bool Inside(const Polygon& p, double x, double y) {
  double sign = 0;
  for (std::size_t i = 0; i < p.v.size(); ++i) {
    const Eigen::Vector2d a = p.v[i], b = p.v[(i + 1) % p.v.size()];
    const double c = (b.x() - a.x()) * (y - a.y()) - (b.y() - a.y()) * (x - a.x());
    if (sign == 0) sign = c;
    if (c * sign < 0) return false;
  }
  return true;
}

// Background 60 with a gentle shading, polygons with 8x8 supersampling (area coverage), Gaussian blur
// (sigma 0.8 px, the simulated camera's), Gaussian noise sigma `noise` DN.
Synthetic Render(const std::vector<Polygon>& polys, double noise, std::uint32_t seed) {
  cv::Mat f(kH, kW, CV_32F);
  for (int y = 0; y < kH; ++y)
    for (int x = 0; x < kW; ++x) {
      double v = 60 + 10 * std::sin(0.013 * x + 0.02 * y);
      for (const Polygon& p : polys) {
        int in = 0;
        for (int sy = 0; sy < 8; ++sy)
          for (int sx = 0; sx < 8; ++sx) in += Inside(p, x - 0.4375 + 0.125 * sx, y - 0.4375 + 0.125 * sy);
        v += (p.level - v) * in / 64.0;
      }
      f.at<float>(y, x) = static_cast<float>(v);
    }
  cv::GaussianBlur(f, f, cv::Size(0, 0), 0.8);
  Lcg rng(seed);
  Synthetic s;
  s.mat.create(kH, kW, CV_8UC1);
  for (int y = 0; y < kH; ++y)
    for (int x = 0; x < kW; ++x)
      s.mat.at<std::uint8_t>(y, x) = static_cast<std::uint8_t>(
          std::clamp(std::lround(f.at<float>(y, x) + noise * rng.Gaussian()), 0L, 255L));
  return s;
}

// A triangle (corners of about 50, 60 and 70 degrees) and a rotated rectangle, vertices at odd subpixel
// positions, shifted right by `dx`.
std::vector<Polygon> Shapes(double dx = 0) {
  Polygon tri{{{40.37, 60.81}, {131.12, 48.26}, {92.55, 148.73}}, 200};
  Polygon rect;
  const double a = 17 * M_PI / 180, c = std::cos(a), s = std::sin(a);
  const Eigen::Vector2d centre(222.41, 121.67);
  for (const auto& [u, v] :
       std::array<std::pair<double, double>, 4>{{{-45, -30}, {45, -30}, {45, 30}, {-45, 30}}})
    rect.v.push_back(centre + Eigen::Vector2d(c * u - s * v, s * u + c * v));
  rect.level = 150;
  std::vector<Polygon> out{tri, rect};
  for (Polygon& p : out)
    for (Eigen::Vector2d& q : p.v) q.x() += dx;
  return out;
}

CornerMeasurer Configured(const CornerConfig& config = {}) {
  CornerMeasurer m;
  EXPECT_TRUE(m.Configure(kW, kH, config).ok());
  return m;
}

bool Contains(const char* s, const char* part) {
  return std::string(s).find(part) != std::string::npos;
}

TEST(CornerMeasure, RefinementMatchesCornerSubPixAndTruth) {
  const std::vector<Polygon> shapes = Shapes();
  const Synthetic im = Render(shapes, 1.5, 7);
  CornerMeasurer m = Configured();  // defaults: Scharr gradients, zero zone 2
  CornerConfig like_cv;             // cv::cornerSubPix's own scheme: central differences
  like_cv.gradient = CornerConfig::Gradient::kCentral;
  like_cv.zero_zone = -1;
  CornerMeasurer mcv = Configured(like_cv);
  const Eigen::Vector2d offsets[] = {{2.3, -1.7}, {-1.6, 2.4}, {0.9, 0.8}};
  double max_ours = 0, max_cv = 0, max_diff = 0, max_same = 0, sum_ours = 0, sum_cv = 0;
  int n = 0;
  for (const Polygon& p : shapes)
    for (const Eigen::Vector2d& truth : p.v)
      for (const Eigen::Vector2d& off : offsets) {
        const Eigen::Vector2d start = truth + off;
        Result<Corner> c = m.RefineAt(im.view(), start);
        ASSERT_TRUE(c.ok()) << c.status().message();
        EXPECT_TRUE(c->converged);
        Result<Corner> ccv = mcv.RefineAt(im.view(), start);
        ASSERT_TRUE(ccv.ok()) << ccv.status().message();
        std::vector<cv::Point2f> cvp{
            cv::Point2f(static_cast<float>(start.x()), static_cast<float>(start.y()))};
        cv::cornerSubPix(im.mat, cvp, cv::Size(5, 5), cv::Size(-1, -1),
                         cv::TermCriteria(cv::TermCriteria::EPS | cv::TermCriteria::COUNT, 40, 0.001));
        const Eigen::Vector2d theirs(cvp[0].x, cvp[0].y);
        const double e_ours = (c->position_px - truth).norm(), e_cv = (theirs - truth).norm();
        const double diff = (c->position_px - theirs).norm(), same = (ccv->position_px - theirs).norm();
        max_ours = std::max(max_ours, e_ours);
        max_cv = std::max(max_cv, e_cv);
        max_diff = std::max(max_diff, diff);
        max_same = std::max(max_same, same);
        sum_ours += e_ours;
        sum_cv += e_cv;
        ++n;
        // Förstner's estimate is pulled into a blurred corner's tip (most for the 52-degree one): a bias
        // both share; the isotropic gradients and the zero zone make the in-house one smaller.
        EXPECT_LE(e_ours, 0.5) << "truth (" << truth.x() << ", " << truth.y() << ")";
        EXPECT_LE(same, 0.005) << "the same scheme as cv::cornerSubPix";
        EXPECT_LT(c->sigma_px(), 0.5);
        EXPECT_GT(c->min_eigenvalue, 8);
      }
  std::printf(
      "refinement, %d starts 1-3 px off 7 vertices: in-house |e| mean %.4f max %.4f px; cornerSubPix "
      "mean %.4f max %.4f px; in-house vs cornerSubPix max %.4f px; in-house with cornerSubPix's "
      "scheme vs cornerSubPix max %.5f px\n",
      n, sum_ours / n, max_ours, sum_cv / n, max_cv, max_diff, max_same);
  EXPECT_LE(sum_ours / n, 0.25);
  EXPECT_LT(sum_ours / n, sum_cv / n);
  EXPECT_LE(max_diff, 0.15);

  // From a click: the strongest response within the search radius, then the refinement.
  for (const Polygon& p : shapes)
    for (const Eigen::Vector2d& truth : p.v) {
      Result<Corner> c = m.RefineCorner(im.view(), truth + Eigen::Vector2d(3.2, -2.6), 8);
      ASSERT_TRUE(c.ok()) << c.status().message();
      EXPECT_LE((c->position_px - truth).norm(), 0.5);
      EXPECT_LE((c->start_px.cast<double>() - truth).norm(), 3.5);
    }
}

TEST(CornerMeasure, MatchesAlongTheRowToAFractionOfAPixel) {
  const double d = 41.37;
  const Synthetic left = Render(Shapes(), 1.5, 11), right = Render(Shapes(-d), 1.5, 12);
  CornerMeasurer m = Configured();
  double max_err = 0, sum = 0;
  int n = 0;
  for (const Polygon& p : Shapes())
    for (const Eigen::Vector2d& truth : p.v) {
      if (truth.x() - d < 15) continue;  // the right partner must be in the image
      Result<Corner> lc = m.RefineCorner(left.view(), truth + Eigen::Vector2d(-2, 2), 6);
      ASSERT_TRUE(lc.ok()) << lc.status().message();
      Result<StereoCorner> s = m.MatchAlongEpipolar(left.view(), right.view(), *lc, 5, 90);
      ASSERT_TRUE(s.ok()) << s.status().message();
      const double e = std::abs(s->disparity_px - d);
      max_err = std::max(max_err, e);
      sum += e;
      ++n;
      EXPECT_LE(e, 0.15);
      EXPECT_LE(std::abs(s->row_diff_px), 0.15);
      EXPECT_NEAR(s->ncc_disparity_px, d, 0.5);
      EXPECT_NEAR(s->lr_disparity_px, d, 0.5);
      EXPECT_GT(s->ncc, 0.95);
      EXPECT_GT(s->sigma_disparity_px, 0.0);
      EXPECT_LT(s->sigma_disparity_px, 0.5);
    }
  std::printf("matching along the row, %d corners, true d %.2f px: |e| mean %.4f max %.4f px\n", n, d,
              sum / n, max_err);
  EXPECT_GE(n, 5);
  EXPECT_LE(sum / n, 0.08);

  // Automatic mode: every vertex with a partner, strongest first, each matched to the true disparity.
  std::array<StereoCorner, 16> found;
  Result<int> k = m.ProposeCorners(left.view(), right.view(), 5, 90, found);
  ASSERT_TRUE(k.ok()) << k.status().message();
  int on_vertex = 0;
  for (int i = 0; i < *k; ++i) {
    double nearest = 1e9;
    for (const Polygon& p : Shapes())
      for (const Eigen::Vector2d& v : p.v)
        nearest = std::min(nearest, (found[i].left.position_px - v).norm());
    if (nearest < 0.6) {
      ++on_vertex;
      EXPECT_NEAR(found[i].disparity_px, d, 0.15);
    }
  }
  std::printf("proposed %d matched corners, %d on true vertices\n", *k, on_vertex);
  EXPECT_GE(on_vertex, n);
}

// A convex quadrilateral with an obtuse (153 degrees) vertex whose edges run 11 and 16 degrees off the rows,
// two acute ones (42, 40) and a blunt one (125), shifted right by `dx`.
std::vector<Polygon> Obtuse(double dx = 0) {
  Polygon q{{{60.3, 150.6}, {160.7, 130.2}, {270.4, 160.9}, {160.2, 210.5}}, 185};
  for (Eigen::Vector2d& v : q.v) v.x() += dx;
  return {q};
}

TEST(CornerMeasure, EdgeLinesRefineObtuseCornersWhereFoerstnerCannot) {
  const std::vector<Eigen::Vector2d> vertices = Obtuse()[0].v;
  const Synthetic im = Render(Obtuse(), 1.5, 21);
  CornerMeasurer m = Configured();  // defaults: edge lines
  const Eigen::Vector2d offsets[] = {{2.3, -1.7}, {-1.6, 2.4}, {0.9, 0.8}};
  double max_edges = 0, sum_edges = 0, sum_forstner = 0;
  int n = 0;
  for (const Eigen::Vector2d& truth : vertices)
    for (const Eigen::Vector2d& off : offsets) {
      Result<Corner> c = m.RefineCorner(im.view(), truth + off, 5);
      ASSERT_TRUE(c.ok()) << c.status().message();
      EXPECT_EQ(c->method, Corner::Method::kEdgeLines) << "truth (" << truth.x() << ", " << truth.y() << ")";
      EXPECT_EQ(c->num_edges, 2);
      const double e = (c->position_px - truth).norm(), ef = (c->forstner_px - truth).norm();
      if (&off == &offsets[0])  // the same from every start: from Förstner's estimate on
        std::printf("vertex (%.1f, %.1f): edge lines |e| %.4f px (1-sigma %.3f), Förstner %.4f px\n",
                    truth.x(), truth.y(), e, c->sigma_px(), ef);
      max_edges = std::max(max_edges, e);
      sum_edges += e;
      sum_forstner += ef;
      ++n;
      EXPECT_LE(e, 0.1);
      EXPECT_LT(c->sigma_px(), 0.2);
    }
  std::printf(
      "edge lines on the quadrilateral, %d clicks: |e| mean %.4f max %.4f px; Förstner mean %.4f px\n", n,
      sum_edges / n, max_edges, sum_forstner / n);
  EXPECT_LT(sum_edges / n, 0.5 * sum_forstner / n);

  // In stereo: every vertex to a few hundredths of a pixel in disparity; Förstner's pair of the obtuse
  // vertex is too weakly defined along its bisector and refused.
  const double d = 41.37;
  const Synthetic left = Render(Obtuse(), 1.5, 22), right = Render(Obtuse(-d), 1.5, 23);
  CornerConfig forstner;
  forstner.refinement = CornerConfig::Refinement::kForstner;
  CornerMeasurer mf = Configured(forstner);
  for (const Eigen::Vector2d& truth : vertices) {
    if (truth.x() - d < 15) continue;
    Result<Corner> lc = m.RefineCorner(left.view(), truth + Eigen::Vector2d(-2, 2), 6);
    ASSERT_TRUE(lc.ok()) << lc.status().message();
    Result<StereoCorner> s = m.MatchAlongEpipolar(left.view(), right.view(), *lc, 5, 90);
    ASSERT_TRUE(s.ok()) << s.status().message();
    EXPECT_EQ(s->right.method, Corner::Method::kEdgeLines);
    Result<Corner> lf = mf.RefineCorner(left.view(), truth + Eigen::Vector2d(-2, 2), 6);
    ASSERT_TRUE(lf.ok()) << lf.status().message();
    Result<StereoCorner> sf = mf.MatchAlongEpipolar(left.view(), right.view(), *lf, 5, 90);
    std::printf(
        "vertex (%.1f, %.1f) in stereo: edge lines d %.4f +- %.3f px (|e| %.4f), row %.3f; Förstner %s\n",
        truth.x(), truth.y(), s->disparity_px, s->sigma_disparity_px, std::abs(s->disparity_px - d),
        s->rect_px.y() - truth.y(), sf.ok() ? "matched" : sf.status().message());
    if (sf.ok()) std::printf("   Förstner d %.4f +- %.3f px\n", sf->disparity_px, sf->sigma_disparity_px);
    if (truth == vertices[1]) {
      EXPECT_FALSE(sf.ok()) << "Förstner's obtuse pair";
    }
    EXPECT_LE(std::abs(s->disparity_px - d), 0.05);
    EXPECT_LE(std::abs(s->rect_px.y() - truth.y()), 0.1);
    EXPECT_LT(s->sigma_disparity_px, 0.2);
  }
}

TEST(CornerMeasure, EdgeLinesFallBackToFoerstnerOnShortEdges) {
  // A 7 px square: a corner for Förstner, but no edge long enough for a line.
  Polygon sq{{{100.3, 100.6}, {107.3, 100.6}, {107.3, 107.6}, {100.3, 107.6}}, 200};
  const Synthetic im = Render({sq}, 1.5, 31);
  CornerMeasurer m = Configured();
  Result<Corner> c = m.RefineCorner(im.view(), {100, 100}, 3);
  ASSERT_TRUE(c.ok()) << c.status().message();
  EXPECT_EQ(c->method, Corner::Method::kForstner);
  EXPECT_EQ(c->position_px, c->forstner_px);
  Result<Corner> e = m.RefineByEdges(im.view(), *c);
  ASSERT_FALSE(e.ok());
  EXPECT_EQ(e.status().code(), Code::kNotFound);
  std::printf("short edges: %s\n", e.status().message());
}

TEST(CornerMeasure, TriangulationPropagatesTheCovariance) {
  // A rectified rig as OpenCV's stereoRectify gives it: f 1600, centre (640, 512), baseline 150 mm.
  Eigen::Matrix4d Q = Eigen::Matrix4d::Zero();
  const double f = 1600, cx = 640, cy = 512, tx = -150;
  Q << 1, 0, 0, -cx, 0, 1, 0, -cy, 0, 0, 0, f, 0, 0, -1 / tx, 0;
  Eigen::Matrix4d robot = Eigen::Matrix4d::Identity();
  robot.block<3, 3>(0, 0) = Eigen::AngleAxisd(0.3, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  robot.block<3, 1>(0, 3) = Eigen::Vector3d(10, -20, 600);
  const double x = 700.3, y = 455.1, d = 400.2;
  Result<MeasuredPoint> p = CornerMeasurer::Triangulate(Q, robot, x, y, d, 0.1, Eigen::Vector2d(0.05, 0.07));
  ASSERT_TRUE(p.ok()) << p.status().message();
  const double z = f * -tx / d;
  EXPECT_NEAR(p->rect_mm.z(), z, 1e-9);
  EXPECT_NEAR(p->rect_mm.x(), (x - cx) * z / f, 1e-9);
  // The covariance against a numerical Jacobian.
  const auto map = [&](double u, double v, double w) {
    const Eigen::Vector4d h = Q * Eigen::Vector4d(u, v, w, 1);
    return Eigen::Vector3d(robot.block<3, 3>(0, 0) * (h.head<3>() / h(3)) + robot.block<3, 1>(0, 3));
  };
  Eigen::Matrix3d J;
  const double h = 1e-4;
  J.col(0) = (map(x + h, y, d) - map(x - h, y, d)) / (2 * h);
  J.col(1) = (map(x, y + h, d) - map(x, y - h, d)) / (2 * h);
  J.col(2) = (map(x, y, d + h) - map(x, y, d - h)) / (2 * h);
  const Eigen::Matrix3d expected =
      J * Eigen::Vector3d(0.05 * 0.05, 0.07 * 0.07, 0.1 * 0.1).asDiagonal() * J.transpose();
  EXPECT_LT((p->covariance_mm2 - expected).norm(), 1e-6 * expected.norm());
  EXPECT_NEAR(p->sigma_mm, std::sqrt(expected.trace()), 1e-9);
  // Depth dominates: dz = z^2 / (f b) * sigma_d.
  EXPECT_NEAR(p->sigma_mm, z * z / (f * -tx) * 0.1, 0.02);
  std::printf("triangulated at z %.1f mm: 1-sigma radius %.4f mm for sigma_d 0.1 px\n", z, p->sigma_mm);

  // Distance and plane with uncertainty.
  MeasuredPoint a, b, c;
  a.position_mm = {0, 0, 0};
  b.position_mm = {30, 40, 0};
  c.position_mm = {0, 10, 0};
  a.covariance_mm2 = b.covariance_mm2 = c.covariance_mm2 = Eigen::Vector3d(0.01, 0.04, 0.09).asDiagonal();
  const Distance3D dist = CornerMeasurer::Distance(a, b);
  EXPECT_NEAR(dist.distance_mm, 50, 1e-12);
  EXPECT_NEAR(dist.sigma_mm, std::sqrt(2 * (0.36 * 0.01 + 0.64 * 0.04)), 1e-12);
  Result<Plane3D> pl = CornerMeasurer::PlaneFrom3(a, b, c);
  ASSERT_TRUE(pl.ok());
  EXPECT_NEAR(std::abs(pl->normal.z()), 1, 1e-12);
  EXPECT_NEAR(pl->offset_mm, 0, 1e-12);
  EXPECT_NEAR(pl->sigma_offset_mm, std::sqrt(3 * 0.09 / 9), 1e-12);
  c.position_mm = {60, 80, 0};
  Result<Plane3D> line = CornerMeasurer::PlaneFrom3(a, b, c);
  ASSERT_FALSE(line.ok());
  EXPECT_TRUE(Contains(line.status().message(), "collinear")) << line.status().message();
  // Behind the camera (negative disparity on this rig) and non-finite input.
  EXPECT_EQ(CornerMeasurer::Triangulate(Q, robot, x, y, -5, 0.1, {0.1, 0.1}).status().code(),
            Code::kOutOfRange);
  EXPECT_EQ(CornerMeasurer::Triangulate(Q, robot, NAN, y, d, 0.1, {0.1, 0.1}).status().code(),
            Code::kInvalidArgument);
}

TEST(CornerMeasure, RefusesClicksWithoutACorner) {
  const Synthetic im = Render(Shapes(), 1.5, 3);
  CornerMeasurer m = Configured();
  // Outside the image, and too near its border for the window.
  Result<Corner> c = m.RefineCorner(im.view(), {-5, 100}, 8);
  ASSERT_FALSE(c.ok());
  EXPECT_EQ(c.status().code(), Code::kOutOfRange);
  EXPECT_TRUE(Contains(c.status().message(), "outside the 320x240 image")) << c.status().message();
  c = m.RefineCorner(im.view(), {kW + 3.0, 10}, 8);
  EXPECT_EQ(c.status().code(), Code::kOutOfRange);
  c = m.RefineCorner(im.view(), {1, 1}, 3);
  EXPECT_EQ(c.status().code(), Code::kOutOfRange);
  EXPECT_TRUE(Contains(c.status().message(), "border")) << c.status().message();
  // A flat area (inside the rectangle, away from its edges) and a straight edge.
  c = m.RefineCorner(im.view(), {222, 122}, 10);
  ASSERT_FALSE(c.ok());
  EXPECT_EQ(c.status().code(), Code::kNotFound);
  EXPECT_TRUE(Contains(c.status().message(), "no corner within 10 px of (222.0, 122.0)"))
      << c.status().message();
  std::printf("flat area: %s\n", c.status().message());
  const Eigen::Vector2d edge_mid = 0.5 * (Shapes()[0].v[0] + Shapes()[0].v[1]);
  c = m.RefineCorner(im.view(), edge_mid, 6);
  ASSERT_FALSE(c.ok());
  EXPECT_EQ(c.status().code(), Code::kNotFound);
  std::printf("straight edge: %s\n", c.status().message());
  // A search radius beyond the configured one, a wrong-sized image, an unconfigured measurer.
  EXPECT_EQ(m.RefineCorner(im.view(), {100, 100}, 500).status().code(), Code::kOutOfRange);
  cv::Mat small(100, 100, CV_8UC1, cv::Scalar(0));
  const Gray8 sv{small.ptr<std::uint8_t>(0), 100, 100, 100};
  EXPECT_EQ(m.RefineCorner(sv, {50, 50}, 5).status().code(), Code::kInvalidArgument);
  CornerMeasurer fresh;
  EXPECT_EQ(fresh.RefineCorner(im.view(), {50, 50}, 5).status().code(), Code::kFailedPrecondition);
  CornerConfig bad;
  bad.window_radius = 1;
  EXPECT_EQ(fresh.Configure(kW, kH, bad).code(), Code::kOutOfRange);

  // A corner whose partner is not in the right image within the disparity range.
  const Synthetic empty = Render({}, 1.5, 4);
  Result<Corner> lc = m.RefineCorner(im.view(), Shapes()[0].v[1], 4);
  ASSERT_TRUE(lc.ok()) << lc.status().message();
  Result<StereoCorner> s = m.MatchAlongEpipolar(im.view(), empty.view(), *lc, 5, 90);
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.status().code(), Code::kNotFound);
  std::printf("no partner: %s\n", s.status().message());
  EXPECT_EQ(m.MatchAlongEpipolar(im.view(), empty.view(), *lc, 90, 5).status().code(), Code::kOutOfRange);
}

#else  // SEAMHEAD_CORNER_FIXTURE: the simulated fixture through the recovered calibration
       // (corner_measure_tests)

// The box's true vertices seen by both cameras of the true rig (no surface nearer than 0.5 mm in front of
// them), clicked a few px off like an operator, measured through the recovered calibration: every one of
// them (the obtuse foot vertex too, whose right view has a shadow wedge along one edge), the mean 3-D error
// within 0.5 mm; Förstner's point estimate alone (refinement kForstner) printed beside each.
TEST(CornerMeasureFixture, ClickedVerticesThroughTheRecoveredCalibration) {
  const std::string src = SEAMHEAD_SOURCE_DIR;
  const char* calib_path = std::getenv("SEAMHEAD_RECOVERED_CALIB");
  ASSERT_TRUE(calib_path && std::filesystem::exists(calib_path))
      << "SEAMHEAD_RECOVERED_CALIB unset or missing (the ctest fixture recovered_calibration makes it)";
  auto rig = fw::LoadRig(src + "/config/rig.yaml");
  auto scene = fw::LoadScene(src + "/config/scenes/fixture.yaml");
  auto config = fw::LoadScanConfig(src + "/config/scan.yaml");
  auto calib = fw::LoadCalibration(calib_path);
  ASSERT_TRUE(rig.ok() && scene.ok() && config.ok()) << "config files";
  ASSERT_TRUE(calib.ok()) << calib.status().message();
  // Only the uniformly lit frame is needed: the fewest patterns, no dense model.
  config->patterns.levels = 1;
  config->capture_dark = false;
  config->mesh_enabled = config->workpiece_enabled = config->seams_enabled = false;
  auto sys = std::make_unique<fw::SimTarget>(2);
  ASSERT_TRUE(sys->Configure(*rig, *scene, *config, &*calib).ok());
  fw::ScanReport report;
  const Status scanned = sys->engine().Scan(&report);
  ASSERT_TRUE(scanned.ok()) << scanned.message();
  const fw::ScanEngine& engine = sys->engine();
  const int uniform = engine.plan().Find(hal::Illumination::kUniform);
  ASSERT_GE(uniform, 0);
  const Gray8 left = engine.rectified(uniform, 0), right = engine.rectified(uniform, 1);
  const Rectification& rect = engine.rectification();
  const double dmin = engine.matcher_config().min_disparity;
  const double dmax = dmin + engine.matcher_config().num_disparities;

  CornerMeasurer m;  // defaults: edge lines
  ASSERT_TRUE(m.Configure(left.width, left.height, {}).ok());
  CornerConfig forstner_config;  // for comparison: Förstner's point estimate alone
  forstner_config.refinement = CornerConfig::Refinement::kForstner;
  CornerMeasurer mf;
  ASSERT_TRUE(mf.Configure(left.width, left.height, forstner_config).ok());
  const StereoCalibration truth = sim::TrueCalibration(*rig);
  const Eigen::Matrix4d cam_from_robot = truth.robot_from_cam.inverse();
  const Eigen::Vector3d centre[2] = {
      truth.robot_from_cam.block<3, 1>(0, 3),
      (truth.robot_from_cam * (Eigen::Vector4d() << -truth.R.transpose() * truth.T, 1).finished()).head<3>()};
  const Eigen::Vector2d offsets[] = {{2.6, -1.9}, {-2.2, 2.4}, {1.5, 2.8}, {-2.9, -1.2}};
  int visible = 0, measured = 0, by_edges = 0, forstner_measured = 0;
  double sum = 0, worst = 0, sum_sigma = 0, forstner_sum = 0, forstner_worst = 0;
  std::vector<std::pair<MeasuredPoint, Eigen::Vector3d> > points;  // measured, true
  points.reserve(64);
  std::size_t measure_allocations = 0;
  for (int i = 0; i < scene->size(); ++i) {
    const sim::Primitive& box = scene->object(i);
    if (box.type != sim::Primitive::Type::kBox) continue;
    for (int v = 0; v < 8; ++v) {
      const Eigen::Vector3d corner = box.pose * Eigen::Vector3d(((v & 1) ? 0.5 : -0.5) * box.size.x(),
                                                                ((v & 2) ? 0.5 : -0.5) * box.size.y(),
                                                                ((v & 4) ? 0.5 : -0.5) * box.size.z());
      bool seen = true;
      for (const Eigen::Vector3d& c : centre) {
        const double dist = (corner - c).norm();
        seen = seen && !scene->Intersect(c, (corner - c) / dist, 1e-6, dist - 0.5, nullptr);
      }
      // Where the true rig sees it: raw left pixel, then the recovered rectification.
      const Eigen::Vector3d p_cam = (cam_from_robot * corner.homogeneous()).head<3>();
      const Eigen::Vector2d raw = rig->left.Project(p_cam);
      const Eigen::Vector3d ray = rect.R1 * calib->left.Ray(raw);
      const Eigen::Vector3d h = rect.P1.block<3, 3>(0, 0) * ray;
      const Eigen::Vector2d px = h.head<2>() / h.z();
      if (!seen || px.x() < 20 || px.y() < 20 || px.x() > left.width - 21 || px.y() > left.height - 21)
        continue;
      const Eigen::Vector2d click = px + offsets[visible % 4];
      ++visible;
      const std::size_t allocs_before = test::AllocationCount();
      Result<MeasuredCorner> r =
          m.Measure(left, right, click, 6, dmin, dmax, rect.Q, engine.robot_from_rect());
      measure_allocations += test::AllocationCount() - allocs_before;
      Result<MeasuredCorner> rf =
          mf.Measure(left, right, click, 6, dmin, dmax, rect.Q, engine.robot_from_rect());
      char forstner[160];
      if (rf.ok()) {
        const double ef = (rf->point.position_mm - corner).norm();
        std::snprintf(forstner, sizeof forstner, "%.3f mm (d %.2f +- %.2f px)", ef, rf->stereo.disparity_px,
                      rf->stereo.sigma_disparity_px);
        ++forstner_measured;
        forstner_sum += ef;
        forstner_worst = std::max(forstner_worst, ef);
      } else {
        std::snprintf(forstner, sizeof forstner, "refused (%.100s)", rf.status().message());
      }
      if (!r.ok()) {
        EXPECT_EQ(r.status().code(), Code::kNotFound);
        std::printf("vertex %d (%.1f %.1f %.1f) at px (%.1f, %.1f): refused: %s; Förstner alone: %s\n", v,
                    corner.x(), corner.y(), corner.z(), px.x(), px.y(), r.status().message(), forstner);
        ADD_FAILURE() << "visible vertex " << v << " refused";
        continue;
      }
      const double e = (r->point.position_mm - corner).norm();
      const StereoCorner& st = r->stereo;
      const bool edges = st.left.method == Corner::Method::kEdgeLines;
      std::printf(
          "vertex %d (%.1f %.1f %.1f) at px (%.1f, %.1f): %s %d+%d lines, corner (%.2f, %.2f) d %.2f +- %.2f "
          "px, "
          "dy %.2f, ncc %.3f: error %.3f mm, 1-sigma %.3f mm; Förstner alone: %s\n",
          v, corner.x(), corner.y(), corner.z(), px.x(), px.y(), edges ? "edges" : "Förstner",
          st.left.num_edges, st.right.num_edges, st.left.position_px.x(), st.left.position_px.y(),
          st.disparity_px, st.sigma_disparity_px, st.row_diff_px, st.ncc, e, r->point.sigma_mm, forstner);
      by_edges += edges;
      ++measured;
      sum += e;
      sum_sigma += r->point.sigma_mm;
      worst = std::max(worst, e);
      points.emplace_back(r->point, corner);
    }
  }
  ASSERT_GT(measured, 0);
  std::printf(
      "fixture vertices: %d visible to both cameras, %d measured (%d by edge lines): mean 3-D error %.3f mm, "
      "max %.3f mm (mean 1-sigma %.3f mm); Förstner alone: %d measured, mean %.3f mm, max %.3f mm\n",
      visible, measured, by_edges, sum / measured, worst, sum_sigma / measured, forstner_measured,
      forstner_measured ? forstner_sum / forstner_measured : 0.0, forstner_worst);
  EXPECT_GE(visible, 7);
  EXPECT_EQ(measured, visible) << "every visible vertex measured";
  EXPECT_EQ(measure_allocations, 0u) << "Measure() allocated after Configure()";
  EXPECT_LE(sum / measured, 0.5) << "the Done-when figure";
  EXPECT_LE(worst, 0.6);
  // Two points give a distance, three a plane.
  if (points.size() >= 3) {
    const Distance3D d = CornerMeasurer::Distance(points[0].first, points[1].first);
    const double true_d = (points[0].second - points[1].second).norm();
    std::printf("distance of the first two vertices: %.3f +- %.3f mm (true %.3f mm)\n", d.distance_mm,
                d.sigma_mm, true_d);
    EXPECT_NEAR(d.distance_mm, true_d, 1.0);
    Result<Plane3D> pl = CornerMeasurer::PlaneFrom3(points[0].first, points[1].first, points[2].first);
    ASSERT_TRUE(pl.ok()) << pl.status().message();
    const Eigen::Vector3d true_n =
        (points[1].second - points[0].second).cross(points[2].second - points[0].second).normalized();
    std::printf("plane of the first three: normal (%.4f %.4f %.4f), %.2f deg from the true one\n",
                pl->normal.x(), pl->normal.y(), pl->normal.z(),
                std::acos(std::min(1.0, std::abs(pl->normal.dot(true_n)))) * 180 / M_PI);
  }

  // Automatic mode: the proposals that lie on a true vertex.
  std::array<StereoCorner, 32> found;
  Result<int> k = m.ProposeCorners(left, right, dmin, dmax, found);
  ASSERT_TRUE(k.ok()) << k.status().message();
  int on_vertex = 0;
  for (int j = 0; j < *k; ++j) {
    Result<MeasuredPoint> p = CornerMeasurer::Triangulate(
        rect.Q, engine.robot_from_rect(), found[j].rect_px.x(), found[j].rect_px.y(), found[j].disparity_px,
        found[j].sigma_disparity_px, found[j].sigma_xy_px);
    if (!p.ok()) continue;
    double nearest = 1e9;
    for (int i = 0; i < scene->size(); ++i) {
      const sim::Primitive& box = scene->object(i);
      if (box.type != sim::Primitive::Type::kBox) continue;
      for (int v = 0; v < 8; ++v)
        nearest = std::min(
            nearest, (p->position_mm - box.pose * Eigen::Vector3d(((v & 1) ? 0.5 : -0.5) * box.size.x(),
                                                                  ((v & 2) ? 0.5 : -0.5) * box.size.y(),
                                                                  ((v & 4) ? 0.5 : -0.5) * box.size.z()))
                         .norm());
    }
    on_vertex += nearest < 1.0;
  }
  std::printf("automatic mode: %d matched corners proposed, %d within 1 mm of a true vertex\n", *k,
              on_vertex);
  EXPECT_GE(on_vertex, 3);
}

#endif  // SEAMHEAD_CORNER_FIXTURE

}  // namespace
}  // namespace seamhead::test_corner_measure
