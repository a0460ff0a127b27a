// Stereo seam: the seams of a synthetic rectified pair (an S-shaped gap on a tilted plate, disparities
// from a known Q) matched along rows, triangulated into the robot frame and checked against the plate's
// dense surface; pieces built by hand for the matching rules and the degenerate cases.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <cstdio>
#include <limits>
#include <vector>

#include "algo/random.h"
#include "algo/seam_features.h"
#include "algo/seam_stereo.h"

namespace seamhead::test_seam_stereo {
namespace {

constexpr int kW = 1280, kH = 1024;
constexpr double kF = 1400, kCx = 640, kCy = 512, kB = 100;  // px, px, px, mm

Eigen::Matrix4d MakeQ() {
  Eigen::Matrix4d Q = Eigen::Matrix4d::Zero();
  Q << 1, 0, 0, -kCx, 0, 1, 0, -kCy, 0, 0, 0, kF, 0, 0, 1.0 / kB, 0;
  return Q;
}

// The plate Z = 500 + 0.2 X (left rectified camera frame, mm).
double DepthAt(double x) {
  return 500.0 / (1.0 - 0.2 * (x - kCx) / kF);
}
double DisparityAt(double x) {
  return kF * kB / DepthAt(x);
}
Eigen::Vector3d PlatePoint(double x, double y) {
  const double z = DepthAt(x);
  return {(x - kCx) * z / kF, (y - kCy) * z / kF, z};
}

// Seam in the left image: centre and half width along the row.
double CentreL(double y) {
  return 640 + 100 * std::sin(2 * M_PI * (y - 100) / 900);
}
double SlopeL(double y) {
  return 100 * 2 * M_PI / 900 * std::cos(2 * M_PI * (y - 100) / 900);
}
double HalfRowL(double y) {
  return 0.5 * (3.5 + 1.5 * y / kH) * std::sqrt(1 + SlopeL(y) * SlopeL(y));
}

// Renders the gap [l(y), r(y)] (4x4 supersampled) on a noisy textured background.
template <typename Interval>
std::vector<std::uint8_t> Render(Interval interval, std::uint32_t seed) {
  std::vector<std::uint8_t> px(static_cast<std::size_t>(kW) * kH);
  Lcg rng(seed);
  for (int y = 0; y < kH; ++y)
    for (int x = 0; x < kW; ++x) {
      const double bg =
          150 + 20 * std::sin(x * 0.013) * std::cos(y * 0.009) + 6 * std::sin(x * 0.41 + y * 0.27);
      double f = 0;
      if (y >= 30 && y <= 990)
        for (int sy = 0; sy < 4; ++sy) {
          double l, r;
          interval(y - 0.375 + 0.25 * sy, &l, &r);
          for (int sx = 0; sx < 4; ++sx) {
            const double xx = x - 0.375 + 0.25 * sx;
            f += xx >= l && xx <= r ? 1.0 / 16 : 0.0;
          }
        }
      const double v = bg * (1 - f) + 35 * f + 5 * rng.Gaussian();
      px[static_cast<std::size_t>(y) * kW + x] =
          static_cast<std::uint8_t>(std::clamp(std::lround(v), 0L, 255L));
    }
  return px;
}

struct StereoScene {
  std::vector<std::uint8_t> left, right;
  std::vector<float> grid;  // robot frame, NaN in the gap
  Eigen::Matrix4d robot_from_rect = Eigen::Matrix4d::Identity();
};

const StereoScene& Scene() {
  static const StereoScene scene = [] {
    StereoScene s;
    s.left = Render(
        [](double y, double* l, double* r) {
          *l = CentreL(y) - HalfRowL(y);
          *r = CentreL(y) + HalfRowL(y);
        },
        1);
    s.right = Render(
        [](double y, double* l, double* r) {
          const double a = CentreL(y) - HalfRowL(y), b = CentreL(y) + HalfRowL(y);
          *l = a - DisparityAt(a);
          *r = b - DisparityAt(b);
        },
        2);
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.linear() = Eigen::AngleAxisd(0.4, Eigen::Vector3d(0.2, 1, 0.3).normalized()).toRotationMatrix();
    T.translation() = Eigen::Vector3d(100, -50, 800);
    s.robot_from_rect = T.matrix();
    s.grid.resize(static_cast<std::size_t>(kW) * kH * 3);
    for (int y = 0; y < kH; ++y)
      for (int x = 0; x < kW; ++x) {
        float* g = &s.grid[3 * (static_cast<std::size_t>(y) * kW + x)];
        const bool gap = y >= 30 && y <= 990 && std::abs(x - CentreL(y)) <= HalfRowL(y) + 1.5;
        const Eigen::Vector3d p = T * PlatePoint(x, y);
        for (int k = 0; k < 3; ++k)
          g[k] = gap ? std::numeric_limits<float>::quiet_NaN() : static_cast<float>(p[k]);
      }
    return s;
  }();
  return scene;
}

TEST(SeamStereo, MatchesTriangulatesAndChecksAnSSeamOnATiltedPlate) {
  const StereoScene& s = Scene();
  SeamDetector2D detector;
  ASSERT_TRUE(detector.Configure(kW, kH, SeamFeatureConfig{}).ok());
  SeamPieces2D left, right;
  ASSERT_TRUE(left.Configure().ok());
  ASSERT_TRUE(right.Configure().ok());
  ASSERT_TRUE(detector.Detect({s.left.data(), kW, kH, kW}, &left).ok());
  ASSERT_TRUE(detector.Detect({s.right.data(), kW, kH, kW}, &right).ok());
  ASSERT_EQ(left.pieces().size(), 1u);
  ASSERT_EQ(right.pieces().size(), 1u);

  SeamMatches matches;
  ASSERT_TRUE(matches.Configure(limits::kMaxSeamPoints).ok());
  SeamStereoConfig sc;
  sc.min_disparity = 200;
  sc.max_disparity = 400;
  SeamMatchStats ms;
  ASSERT_TRUE(MatchSeamPieces(left, right, sc, &matches, &ms).ok());
  ASSERT_EQ(matches.pieces().size(), 1u);
  EXPECT_EQ(ms.matched_pieces, 1);
  EXPECT_GT(ms.rows, 900);
  double d_err = 0, d_max = 0;
  for (const SeamMatch& m : matches.all()) {
    const double a = CentreL(m.y) - HalfRowL(m.y), b = CentreL(m.y) + HalfRowL(m.y);
    const double want = 0.5 * (DisparityAt(a) + DisparityAt(b));
    d_err += (m.d_centre - want) * (m.d_centre - want);
    d_max = std::max(d_max, std::abs(m.d_centre - want));
  }
  d_err = std::sqrt(d_err / matches.size());

  SeamPoints3D points;
  ASSERT_TRUE(points.Configure(limits::kMaxSeamPoints).ok());
  int skipped = -1;
  ASSERT_TRUE(TriangulateSeam(matches, MakeQ(), s.robot_from_rect, &points, &skipped).ok());
  EXPECT_EQ(skipped, 0);
  ASSERT_EQ(points.size(), matches.size());
  const Eigen::Isometry3d T(s.robot_from_rect);
  double e2 = 0, emax = 0, gap_err = 0, tan_max = 0;
  for (const SeamPoint3D& p : points.all()) {
    // Truth: the plate point under the true centre of the gap (midpoint of the two true edges).
    const double y = p.row, a = CentreL(y) - HalfRowL(y), b = CentreL(y) + HalfRowL(y);
    const Eigen::Vector3d pa = T * PlatePoint(a, y), pb = T * PlatePoint(b, y), want = 0.5 * (pa + pb);
    const double e = (p.position_mm - want).norm();
    e2 += e * e;
    emax = std::max(emax, e);
    const Eigen::Vector3d t =
        (T * PlatePoint(CentreL(y + 0.5), y + 0.5) - T * PlatePoint(CentreL(y - 0.5), y - 0.5)).normalized();
    const double true_gap = (pb - pa - (pb - pa).dot(t) * t).norm();
    gap_err += p.gap_mm - true_gap;
    if (p.row > 40 && p.row < 980)
      tan_max = std::max(tan_max, std::acos(std::min(1.0, p.tangent.dot(t))) * 180 / M_PI);
    EXPECT_TRUE(p.position_mm.allFinite() && std::isfinite(p.gap_mm));
  }
  const int n = points.size();
  std::printf(
      "stereo seam: %d rows matched, disparity rms %.4f px max %.4f px; 3-D centre rms %.4f mm max %.4f mm; "
      "gap mean error %+.4f mm; tangent max error %.2f deg\n",
      n, d_err, d_max, std::sqrt(e2 / n), emax, gap_err / n, tan_max);
  EXPECT_LT(d_err, 0.05);
  EXPECT_LT(std::sqrt(e2 / n), 0.05);
  EXPECT_LT(emax, 0.2);
  EXPECT_LT(std::abs(gap_err / n), 0.05);
  EXPECT_LT(tan_max, 3.0);

  // Surface check: every true point is on the plate; a point lifted by 2 mm is rejected and counted.
  const PointGrid grid{s.grid.data(), kW, kH};
  SeamSurfaceConfig cc;
  cc.remove_rejected = false;
  SeamSurfaceStats st;
  ASSERT_TRUE(CheckSeamAgainstSurface(grid, cc, &points, &st).ok());
  EXPECT_EQ(st.rejected, 0);
  EXPECT_EQ(st.checked, n);
  double dist_max = 0;
  for (const SeamPoint3D& p : points.all()) dist_max = std::max(dist_max, p.surface_dist_mm);
  const Eigen::Vector3d normal = T.linear() * Eigen::Vector3d(-0.2, 0, 1).normalized();
  int lifted = 0;
  for (const SeamRange& r : points.pieces())
    for (SeamPoint3D& p : points.items(r))
      if (static_cast<int>(p.row) % 10 == 0) {
        p.position_mm += 2.0 * normal;
        ++lifted;
      }
  cc.remove_rejected = true;
  ASSERT_TRUE(CheckSeamAgainstSurface(grid, cc, &points, &st).ok());
  std::printf("surface check: on-surface distance max %.4f mm; %d of %d lifted points rejected\n", dist_max,
              st.rejected, lifted);
  EXPECT_LT(dist_max, 0.1);
  EXPECT_EQ(st.rejected, lifted);
  EXPECT_EQ(points.size(), n - lifted);
  for (const SeamPoint3D& p : points.all()) EXPECT_NE(p.surface, SeamPoint3D::Surface::kOffSurface);
}

// Hand-made pieces: a vertical seam at x0 over rows [first, first + count).
void AddPiece(SeamPieces2D* pieces, int first, int count, double x0, double width = 4) {
  SeamSample2D* s = pieces->Append(first, count);
  ASSERT_NE(s, nullptr);
  for (int i = 0; i < count; ++i) {
    s[i].y = static_cast<float>(first + i);
    s[i].left_x = static_cast<float>(x0 - width / 2);
    s[i].right_x = static_cast<float>(x0 + width / 2);
    s[i].centre_x = static_cast<float>(x0);
    s[i].width_px = static_cast<float>(width);
    s[i].quality = 1;
  }
}

TEST(SeamStereo, PairsPiecesByRowsAndDisparityRange) {
  SeamPieces2D left, right;
  ASSERT_TRUE(left.Configure(4000).ok());
  ASSERT_TRUE(right.Configure(4000).ok());
  AddPiece(&left, 100, 300, 700);
  AddPiece(&left, 500, 100, 300);
  AddPiece(&left, 800, 50, 900);       // no right partner in range
  AddPiece(&right, 150, 300, 420);     // d = 280 with the first, rows 150..399
  AddPiece(&right, 90, 400, 100);      // d = 600: out of range
  AddPiece(&right, 480, 60, 40);       // d = 260 with the second, rows 500..539
  AddPiece(&right, 560, 100, 50, 12);  // d = 250, but 3x the width
  SeamMatches m;
  ASSERT_TRUE(m.Configure(1000).ok());
  SeamStereoConfig c;
  c.min_disparity = 200;
  c.max_disparity = 400;
  SeamMatchStats st;
  ASSERT_TRUE(MatchSeamPieces(left, right, c, &m, &st).ok());
  ASSERT_EQ(m.pieces().size(), 2u);
  EXPECT_EQ(st.matched_pieces, 2);
  EXPECT_EQ(st.unmatched_pieces, 1);
  EXPECT_EQ(m.pieces()[0].count, 250);
  EXPECT_EQ(m.items(m.pieces()[0])[0].y, 150);
  EXPECT_FLOAT_EQ(m.items(m.pieces()[0])[0].d_centre, 280);
  EXPECT_EQ(m.pieces()[1].count, 40);
  EXPECT_FLOAT_EQ(m.items(m.pieces()[1])[0].d_left, 260);
  // Capacity: rows beyond it are counted, never written.
  SeamMatches small;
  ASSERT_TRUE(small.Configure(100).ok());
  ASSERT_TRUE(MatchSeamPieces(left, right, c, &small, &st).ok());
  EXPECT_EQ(small.size(), 100);
  EXPECT_EQ(st.overflow, 190);
}

TEST(SeamStereo, DegenerateInputsFailClearly) {
  SeamPieces2D left, right;
  ASSERT_TRUE(left.Configure(100).ok());
  ASSERT_TRUE(right.Configure(100).ok());
  SeamMatches m;
  SeamStereoConfig c;
  EXPECT_EQ(MatchSeamPieces(left, right, c, &m).code(), Code::kInvalidArgument);  // output not configured
  ASSERT_TRUE(m.Configure(100).ok());
  c.min_disparity = 10;
  c.max_disparity = 5;
  Status s = MatchSeamPieces(left, right, c, &m);
  EXPECT_EQ(s.code(), Code::kOutOfRange);
  EXPECT_STREQ(s.message(), "seam stereo: disparity range [10, 5] px is empty");
  ASSERT_TRUE(MatchSeamPieces(left, right, SeamStereoConfig{}, &m).ok());  // no seams: nothing, no error
  EXPECT_EQ(m.size(), 0);
  SeamPoints3D pts;
  ASSERT_TRUE(pts.Configure(100).ok());
  Eigen::Matrix4d Q = MakeQ();
  Q(0, 0) = NAN;
  s = TriangulateSeam(m, Q, Eigen::Matrix4d::Identity(), &pts);
  EXPECT_EQ(s.code(), Code::kInvalidArgument);
  EXPECT_STREQ(s.message(), "seam triangulation: Q or robot_from_rect is not finite");
  // Zero and negative disparities are skipped (no point at infinity or behind the camera).
  AddPiece(&left, 0, 20, 100);
  AddPiece(&right, 0, 20, 100);
  c = {};
  c.min_disparity = -10;
  ASSERT_TRUE(MatchSeamPieces(left, right, c, &m).ok());
  int skipped = 0;
  ASSERT_TRUE(TriangulateSeam(m, MakeQ(), Eigen::Matrix4d::Identity(), &pts, &skipped).ok());
  EXPECT_EQ(pts.size(), 0);
  EXPECT_EQ(skipped, 20);
  const PointGrid empty;
  EXPECT_EQ(CheckSeamAgainstSurface(empty, {}, &pts).code(), Code::kInvalidArgument);
}

}  // namespace
}  // namespace seamhead::test_seam_stereo
