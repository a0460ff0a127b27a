// Plane, quadric and cylinder fits and the plane rectangle on synthetic points with known parameters,
// Gaussian noise and a few % gross outliers; degenerate input must fail clearly, never give NaN.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <Eigen/Geometry>
#include <cmath>
#include <cstdio>
#include <random>
#include <string>
#include <vector>

#include "algo/fit_cylinder.h"
#include "algo/fit_plane.h"
#include "algo/fit_quadric.h"
#include "algo/min_area_rect.h"

namespace seamhead::test_fit {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180;

double AngleDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {  // between lines (sign-free)
  return std::acos(std::min(1.0, std::fabs(a.normalized().dot(b.normalized())))) / kDeg;
}

bool Has(const Status& s, const char* part) {
  return std::string(s.message()).find(part) != std::string::npos;
}

// Moves a fraction of the points 2..10 mm along `dir(i)`.
template <typename Dir>
void AddOutliers(std::vector<Eigen::Vector3d>* pts, double fraction, std::mt19937* rng, Dir dir) {
  std::uniform_real_distribution<double> uni(0, 1);
  for (std::size_t i = 0; i < pts->size(); ++i)
    if (uni(*rng) < fraction) (*pts)[i] += (uni(*rng) < 0.5 ? -1 : 1) * (2 + 8 * uni(*rng)) * dir(i);
}

struct PlaneCase {
  Eigen::Vector3d n, c, u, v;
  std::vector<Eigen::Vector3d> pts;
};

PlaneCase MakePlane(double sigma, double outliers, unsigned seed) {
  PlaneCase pc;
  pc.n = Eigen::Vector3d(0.3, -0.2, 0.93).normalized();
  pc.c = Eigen::Vector3d(300, -50, 400);
  pc.u = pc.n.unitOrthogonal();
  pc.v = pc.n.cross(pc.u);
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> ux(-50, 50), uy(-30, 30);
  std::normal_distribution<double> g(0, sigma);
  for (int i = 0; i < 5000; ++i) pc.pts.push_back(pc.c + ux(rng) * pc.u + uy(rng) * pc.v + g(rng) * pc.n);
  AddOutliers(&pc.pts, outliers, &rng, [&](std::size_t) { return pc.n; });
  return pc;
}

TEST(FitPlane, RecoversTiltedPlaneWithNoiseAndOutliers) {
  for (double sigma : {0.05, 0.2}) {
    const PlaneCase pc = MakePlane(sigma, 0.03, 11);
    const Result<PlaneFit> fit = FitPlane(pc.pts);
    ASSERT_TRUE(fit.ok()) << fit.status().message();
    const double angle = AngleDeg(fit->normal, pc.n), offset = std::fabs(fit->Distance(pc.c));
    std::printf("plane sigma %.2f: normal %.4f deg, offset %.4f mm, rms %.4f mm, inliers %d/5000\n", sigma,
                angle, offset, fit->rms_mm, fit->inliers);
    EXPECT_LT(angle, 0.05);
    EXPECT_LT(offset, 0.02);
    EXPECT_NEAR(fit->rms_mm, sigma, 0.1 * sigma);
    EXPECT_GT(fit->inliers, 0.95 * 5000);
    EXPECT_NEAR(fit->normal.norm(), 1.0, 1e-12);
  }
}

// The same plane fitted by Open3D (an independent implementation): RANSAC inliers within 0.5 mm, then
// the smallest eigenvector of their covariance. Skipped if /usr/bin/python3 has no open3d.
TEST(FitPlane, AgreesWithOpen3d) {
  const PlaneCase pc = MakePlane(0.1, 0.03, 12);
  const Result<PlaneFit> fit = FitPlane(pc.pts);
  ASSERT_TRUE(fit.ok()) << fit.status().message();
  const std::string path = "/tmp/seamhead_fit_plane_" + std::to_string(::getpid()) + ".xyz";
  FILE* f = std::fopen(path.c_str(), "w");
  ASSERT_NE(f, nullptr);
  for (const Eigen::Vector3d& p : pc.pts) std::fprintf(f, "%.9g %.9g %.9g\n", p.x(), p.y(), p.z());
  std::fclose(f);
#ifdef SEAMHEAD_SOURCE_DIR
  const std::string src = SEAMHEAD_SOURCE_DIR;
#else
  const std::string src = std::string(__FILE__).substr(0, std::string(__FILE__).rfind("/tests/"));
#endif
  char args[256];
  std::snprintf(args, sizeof args, " %.12g %.12g %.12g %.12g %.12g %.12g", fit->normal.x(), fit->normal.y(),
                fit->normal.z(), fit->point_mm.x(), fit->point_mm.y(), fit->point_mm.z());
  const std::string cmd =
      "/usr/bin/python3 " + src + "/tests/scripts/check_plane_fit_open3d.py " + path + args;
  FILE* pipe = ::popen(cmd.c_str(), "r");
  ASSERT_NE(pipe, nullptr);
  char line[512] = {};
  std::string out;
  while (std::fgets(line, sizeof line, pipe)) out += line;
  const int rc = ::pclose(pipe);
  std::remove(path.c_str());
  if (WIFEXITED(rc) && WEXITSTATUS(rc) == 77)
    GTEST_SKIP() << "python3-open3d is not installed (scripts/install-deps brings it): " << out;
  std::printf("%s", out.c_str());
  EXPECT_TRUE(WIFEXITED(rc) && WEXITSTATUS(rc) == 0) << out;
}

TEST(FitPlane, DegenerateInputFailsClearly) {
  std::vector<Eigen::Vector3d> two = {{0, 0, 0}, {1, 0, 0}};
  Result<PlaneFit> r = FitPlane(two);
  ASSERT_FALSE(r.ok());
  EXPECT_TRUE(Has(r.status(), "need at least 3")) << r.status().message();
  std::vector<Eigen::Vector3d> line;
  for (int i = 0; i < 50; ++i) line.push_back(Eigen::Vector3d(1, 2, 3) * i + Eigen::Vector3d(5, 0, 0));
  r = FitPlane(line);
  ASSERT_FALSE(r.ok());
  EXPECT_TRUE(Has(r.status(), "collinear")) << r.status().message();
  std::vector<Eigen::Vector3d> same(10, Eigen::Vector3d(1, 1, 1));
  r = FitPlane(same);
  ASSERT_FALSE(r.ok());
  EXPECT_TRUE(Has(r.status(), "one point")) << r.status().message();
  PlaneCase pc = MakePlane(0.1, 0, 3);
  pc.pts[17].y() = std::nan("");
  r = FitPlane(pc.pts);
  ASSERT_FALSE(r.ok());
  EXPECT_TRUE(Has(r.status(), "point 17 is not finite")) << r.status().message();
}

// Quadric coefficient vector [x2 y2 z2 xy xz yz x y z 1] of an implicit function given as A, b, c.
Eigen::Matrix<double, 10, 1> Coefficients(const Eigen::Matrix3d& A, const Eigen::Vector3d& b, double c) {
  Eigen::Matrix<double, 10, 1> q;
  q << A(0, 0), A(1, 1), A(2, 2), 2 * A(0, 1), 2 * A(0, 2), 2 * A(1, 2), b(0), b(1), b(2), c;
  return q.normalized();
}

// Ellipsoid (x-c)^T R diag(1/a^2) R^T (x-c) = 1, or the saddle z' = x'^2/(2 r1) - y'^2/(2 r2) in a frame.
struct QuadricCase {
  Eigen::Matrix<double, 10, 1> q;
  std::vector<Eigen::Vector3d> truth, pts;
};

QuadricCase MakeEllipsoidCap(double sigma, double outliers) {
  QuadricCase qc;
  const Eigen::Vector3d c(200, 100, 300), ax(60, 40, 30);
  const Eigen::Matrix3d R =
      Eigen::AngleAxisd(0.4, Eigen::Vector3d(1, 2, 0.5).normalized()).toRotationMatrix();
  const Eigen::Matrix3d A = R * ax.cwiseInverse().cwiseAbs2().asDiagonal() * R.transpose();
  qc.q = Coefficients(A, -2 * A * c, c.dot(A * c) - 1);
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(0, 1);
  std::normal_distribution<double> g(0, sigma);
  std::vector<Eigen::Vector3d> normals;
  while (qc.truth.size() < 6000) {
    // cap: polar angle up to 60 deg around the local +z axis
    const double th = std::acos(1 - u(rng) * (1 - std::cos(60 * kDeg))), ph = 2 * kPi * u(rng);
    const Eigen::Vector3d s(ax.x() * std::sin(th) * std::cos(ph), ax.y() * std::sin(th) * std::sin(ph),
                            ax.z() * std::cos(th));
    const Eigen::Vector3d p = c + R * s;
    const Eigen::Vector3d n = (A * (p - c)).normalized();
    qc.truth.push_back(p);
    qc.pts.push_back(p + g(rng) * n);
    normals.push_back(n);
  }
  AddOutliers(&qc.pts, outliers, &rng, [&](std::size_t i) { return normals[i]; });
  return qc;
}

QuadricCase MakeSaddle(double sigma, double outliers) {
  QuadricCase qc;
  const double r1 = 100, r2 = 80;
  const Eigen::Vector3d c(-150, 250, 350);
  const Eigen::Matrix3d R =
      Eigen::AngleAxisd(0.3, Eigen::Vector3d(0.2, 1, 0.3).normalized()).toRotationMatrix();
  // local f = x^2/(2 r1) - y^2/(2 r2) - z; world p = c + R l  =>  l = R^T (p - c)
  const Eigen::Matrix3d Al = Eigen::Vector3d(1 / (2 * r1), -1 / (2 * r2), 0).asDiagonal();
  const Eigen::Vector3d bl(0, 0, -1);
  const Eigen::Matrix3d A = R * Al * R.transpose();
  const Eigen::Vector3d b = R * bl - 2 * A * c;
  qc.q = Coefficients(A, b, c.dot(A * c) - (R * bl).dot(c));
  std::mt19937 rng(9);
  std::uniform_real_distribution<double> u(-40, 40);
  std::normal_distribution<double> g(0, sigma);
  std::vector<Eigen::Vector3d> normals;
  for (int i = 0; i < 6000; ++i) {
    const double x = u(rng), y = u(rng);
    const Eigen::Vector3d l(x, y, x * x / (2 * r1) - y * y / (2 * r2));
    const Eigen::Vector3d nl = Eigen::Vector3d(x / r1, -y / r2, -1).normalized();
    const Eigen::Vector3d p = c + R * l, n = R * nl;
    qc.truth.push_back(p);
    qc.pts.push_back(p + g(rng) * n);
    normals.push_back(n);
  }
  AddOutliers(&qc.pts, outliers, &rng, [&](std::size_t i) { return normals[i]; });
  return qc;
}

void CheckQuadric(const char* name, const QuadricCase& qc, double sigma) {
  const Result<QuadricFit> fit = FitQuadric(qc.pts);
  ASSERT_TRUE(fit.ok()) << fit.status().message();
  double s2 = 0, worst = 0;
  for (const Eigen::Vector3d& p : qc.truth) {
    const double d = fit->SampsonDistance(p);
    s2 += d * d;
    worst = std::max(worst, d);
  }
  const double truth_rms = std::sqrt(s2 / qc.truth.size());
  const double cosang = std::fabs(Eigen::Map<const Eigen::Matrix<double, 10, 1>>(fit->q).dot(qc.q));
  std::printf(
      "quadric %s sigma %.2f: rms %.4f mm, inliers %d/%zu, true surface off by rms %.4f / max %.4f mm, "
      "|cos(q, q_true)| 1 - %.2e\n",
      name, sigma, fit->rms_mm, fit->inliers, qc.pts.size(), truth_rms, worst, 1 - cosang);
  EXPECT_NEAR(fit->rms_mm, sigma, 0.15 * sigma);
  EXPECT_LT(truth_rms, 0.01);
  EXPECT_LT(worst, 0.05);
  EXPECT_GT(cosang,
            1 - 1e-3);  // the surface is the figure of merit; coefficients drift along flat directions
  for (double c : fit->q) EXPECT_TRUE(std::isfinite(c));
}

TEST(FitQuadric, EllipsoidCap) {
  CheckQuadric("ellipsoid cap", MakeEllipsoidCap(0.05, 0.02), 0.05);
}

TEST(FitQuadric, SaddleHyperbolicParaboloid) {
  CheckQuadric("saddle", MakeSaddle(0.05, 0.02), 0.05);
}

TEST(FitQuadric, DegenerateInputFailsClearly) {
  std::vector<Eigen::Vector3d> few(8, Eigen::Vector3d(1, 2, 3));
  Result<QuadricFit> r = FitQuadric(few);
  ASSERT_FALSE(r.ok());
  EXPECT_TRUE(Has(r.status(), "need at least 9")) << r.status().message();
  const PlaneCase pc = MakePlane(0.0, 0, 4);
  r = FitQuadric(pc.pts);
  ASSERT_FALSE(r.ok());
  EXPECT_TRUE(Has(r.status(), "do not determine one quadric")) << r.status().message();
  const PlaneCase noisy = MakePlane(0.1, 0, 4);
  r = FitQuadric(noisy.pts);
  ASSERT_FALSE(r.ok());
  std::printf("noisy plane to the quadric fit: %s\n", r.status().message());
  std::vector<Eigen::Vector3d> line;
  for (int i = 0; i < 50; ++i) line.push_back(Eigen::Vector3d(1, 2, 3) * i);
  EXPECT_FALSE(FitQuadric(line).ok());
  QuadricCase qc = MakeSaddle(0.05, 0);
  qc.pts[3].z() = std::nan("");
  r = FitQuadric(qc.pts);
  ASSERT_FALSE(r.ok());
  EXPECT_TRUE(Has(r.status(), "point 3 is not finite")) << r.status().message();
}

struct CylinderCase {
  Eigen::Vector3d d, a;  // axis direction, axis point at the middle
  double r, length;
  std::vector<Eigen::Vector3d> pts, normals;
};

// Points on an arc of `arc_deg` around the axis, normals with ~normal_noise_deg of noise.
CylinderCase MakeCylinder(double r, double arc_deg, double sigma, double outliers, double normal_noise_deg,
                          unsigned seed) {
  CylinderCase cc;
  cc.d = Eigen::Vector3d(0.8, 0.5, 0.2).normalized();
  cc.a = Eigen::Vector3d(250, -80, 320);
  cc.r = r;
  cc.length = 120;
  const Eigen::Vector3d u = cc.d.unitOrthogonal(), v = cc.d.cross(u);
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> ut(-60, 60), uphi(-arc_deg / 2 * kDeg, arc_deg / 2 * kDeg);
  std::normal_distribution<double> g(0, sigma), gn(0, normal_noise_deg * kDeg);
  for (int i = 0; i < 8000; ++i) {
    const double t = ut(rng), phi = uphi(rng);
    const Eigen::Vector3d radial = std::cos(phi) * u + std::sin(phi) * v;
    cc.pts.push_back(cc.a + t * cc.d + (r + g(rng)) * radial);
    const Eigen::Vector3d n = (radial + gn(rng) * cc.d + gn(rng) * radial.cross(cc.d)).normalized();
    cc.normals.push_back(i % 2 ? n : -n);  // any sign
  }
  AddOutliers(&cc.pts, outliers, &rng, [&](std::size_t i) {
    return (cc.pts[i] - cc.a - (cc.pts[i] - cc.a).dot(cc.d) * cc.d).normalized();
  });
  return cc;
}

double AxisDistance(const CylinderFit& f, const Eigen::Vector3d& p) {  // of p from the fitted axis line
  const Eigen::Vector3d q = p - f.axis_point_mm;
  return (q - q.dot(f.axis_dir) * f.axis_dir).norm();
}

TEST(FitCylinder, RecoversPipeWithNoiseAndOutliers) {
  struct Case {
    double r, arc, sigma;
  };
  for (const Case& k : {Case{25, 180, 0.1}, Case{25, 60, 0.1}, Case{60, 120, 0.2}, Case{8, 240, 0.05}}) {
    const CylinderCase cc = MakeCylinder(k.r, k.arc, k.sigma, 0.03, 2.0, 21);
    const Result<CylinderFit> fit = FitCylinder(cc.pts, cc.normals);
    ASSERT_TRUE(fit.ok()) << fit.status().message();
    const double axis_deg = AngleDeg(fit->axis_dir, cc.d), off = AxisDistance(*fit, cc.a);
    std::printf(
        "cylinder r %.0f arc %.0f sigma %.2f: radius %+.4f mm, axis %.4f deg, axis offset %.4f mm, "
        "length %.2f mm (true 120), rms %.4f mm, inliers %d/8000, arc %.1f deg, %d LM iterations\n",
        k.r, k.arc, k.sigma, fit->radius_mm - k.r, axis_deg, off, fit->length_mm, fit->rms_mm, fit->inliers,
        fit->arc_deg, fit->iterations);
    // Tolerances: the small arc constrains radius and axis position least.
    const double radius_tol = k.arc < 90 ? 0.15 : 0.05;
    EXPECT_NEAR(fit->radius_mm, k.r, radius_tol);
    EXPECT_LT(axis_deg, 0.1);
    EXPECT_LT(off, k.arc < 90 ? 0.15 : 0.05);
    EXPECT_NEAR(fit->length_mm, cc.length, 0.5);
    EXPECT_NEAR(fit->rms_mm, k.sigma, 0.15 * k.sigma);
    EXPECT_NEAR(std::fabs((fit->axis_point_mm - cc.a).dot(cc.d)), 0.0, 0.5);  // middle of the extent
  }
}

TEST(FitCylinder, FlatPatchIsNotACylinder) {
  const PlaneCase pc = MakePlane(0.1, 0.0, 8);
  std::vector<Eigen::Vector3d> normals;
  std::mt19937 rng(1);
  std::normal_distribution<double> gn(0, 1.0 * kDeg);
  for (std::size_t i = 0; i < pc.pts.size(); ++i)
    normals.push_back((pc.n + gn(rng) * pc.u + gn(rng) * pc.v).normalized());
  Result<CylinderFit> r = FitCylinder(pc.pts, normals);
  ASSERT_FALSE(r.ok());
  std::printf("plane to the cylinder fit: %s\n", r.status().message());
  EXPECT_TRUE(Has(r.status(), "flat")) << r.status().message();
  // A nearly flat arc: r = 5 m over 100 mm, normals spanning ~1 deg, sagitta 0.25 mm.
  const CylinderCase big = MakeCylinder(5000, 1.15, 0.1, 0, 0.5, 3);
  r = FitCylinder(big.pts, big.normals);
  ASSERT_FALSE(r.ok());
  std::printf("r = 5 m arc to the cylinder fit: %s\n", r.status().message());
  // Even with the normals' check disabled, the fit does not return a huge cylinder.
  CylinderOptions loose;
  loose.min_arc_deg = 0;
  r = FitCylinder(pc.pts, normals, loose);
  ASSERT_FALSE(r.ok());
  std::printf("plane, normals check off: %s\n", r.status().message());
  r = FitCylinder(big.pts, big.normals, loose);
  ASSERT_FALSE(r.ok());
  std::printf("r = 5 m arc, normals check off: %s\n", r.status().message());
  EXPECT_TRUE(Has(r.status(), "flat")) << r.status().message();
  loose.max_radius_mm = 1e5;  // and the radius check too: the sagitta check remains
  r = FitCylinder(big.pts, big.normals, loose);
  ASSERT_FALSE(r.ok());
  std::printf("r = 5 m arc, normals and radius checks off: %s\n", r.status().message());
  EXPECT_TRUE(Has(r.status(), "flat")) << r.status().message();
}

TEST(FitCylinder, DegenerateInputFailsClearly) {
  CylinderCase cc = MakeCylinder(25, 180, 0.1, 0, 2, 5);
  std::vector<Eigen::Vector3d> five(cc.pts.begin(), cc.pts.begin() + 5);
  Result<CylinderFit> r = FitCylinder(five, cc.normals);
  ASSERT_FALSE(r.ok());
  EXPECT_TRUE(Has(r.status(), "need at least 6")) << r.status().message();
  r = FitCylinder(cc.pts, std::span<const Eigen::Vector3d>(cc.normals.data(), 2));
  ASSERT_FALSE(r.ok());
  EXPECT_TRUE(Has(r.status(), "usable normals")) << r.status().message();
  std::vector<Eigen::Vector3d> line;
  for (int i = 0; i < 100; ++i) line.push_back(cc.a + i * cc.d);  // collinear points along the axis
  r = FitCylinder(line, cc.normals);
  ASSERT_FALSE(r.ok());
  std::printf("collinear points to the cylinder fit: %s\n", r.status().message());
  cc.pts[42].x() = std::nan("");
  r = FitCylinder(cc.pts, cc.normals);
  ASSERT_FALSE(r.ok());
  EXPECT_TRUE(Has(r.status(), "point 42 is not finite")) << r.status().message();
  cc.pts[42].x() = 0;
  cc.normals[7].y() = std::nan("");
  r = FitCylinder(cc.pts, cc.normals);
  ASSERT_FALSE(r.ok());
  EXPECT_TRUE(Has(r.status(), "normal 7 is not finite")) << r.status().message();
}

TEST(MinAreaRectangle, RotatedPlateInTiltedPlane) {
  const Eigen::Vector3d n = Eigen::Vector3d(0.2, 0.3, 0.93).normalized(), c(120, 40, 250);
  const Eigen::Vector3d e1 = n.unitOrthogonal(), e2 = n.cross(e1);
  const double rot = 30 * kDeg, L = 120, W = 80;
  const Eigen::Vector3d a = std::cos(rot) * e1 + std::sin(rot) * e2, b = n.cross(a);
  std::mt19937 rng(2);
  std::normal_distribution<double> g(0, 0.1);
  std::vector<Eigen::Vector3d> pts;
  for (double x = -L / 2; x <= L / 2 + 1e-9; x += 0.5)
    for (double y = -W / 2; y <= W / 2 + 1e-9; y += 0.5) pts.push_back(c + x * a + y * b + g(rng) * n);
  pts.push_back(c + 5.0 * n + 100.0 * a);  // off the plane: ignored
  MinAreaRectangle mar;
  ASSERT_TRUE(mar.Configure(static_cast<int>(pts.size())).ok());
  const Result<PlaneRectangle> r = mar.Fit(pts, n, c, 0.5);
  ASSERT_TRUE(r.ok()) << r.status().message();
  double corner = 1e9;
  for (int k = 0; k < 4; ++k) {
    const Eigen::Vector3d t = c + (k & 1 ? 1 : -1) * L / 2 * a + (k & 2 ? 1 : -1) * W / 2 * b;
    double best = 1e9;
    for (const auto& q : r->corners_mm) best = std::min(best, (q - t).norm());
    corner = std::max(corner == 1e9 ? 0 : corner, best);
  }
  std::printf(
      "rectangle: extent %.3f x %.3f mm (true 120 x 80), worst corner %.3f mm, hull %d vertices, "
      "length axis %.3f deg off\n",
      r->extent_mm[0], r->extent_mm[1], corner, r->hull_vertices, AngleDeg(r->length_dir, a));
  EXPECT_NEAR(r->extent_mm[0], L, 0.3);
  EXPECT_NEAR(r->extent_mm[1], W, 0.3);
  EXPECT_LT(corner, 0.3);
  EXPECT_LT(AngleDeg(r->length_dir, a), 0.2);
  EXPECT_EQ(r->points, static_cast<int>(pts.size()) - 1);
}

TEST(MinAreaRectangle, DegenerateInputFailsClearly) {
  MinAreaRectangle mar;
  ASSERT_TRUE(mar.Configure(100).ok());
  std::vector<Eigen::Vector3d> line;
  for (int i = 0; i < 20; ++i) line.push_back(Eigen::Vector3d(i, 2 * i, 0));
  Result<PlaneRectangle> r = mar.Fit(line, Eigen::Vector3d::UnitZ(), Eigen::Vector3d::Zero(), 1.0);
  ASSERT_FALSE(r.ok());
  EXPECT_TRUE(Has(r.status(), "collinear")) << r.status().message();
  std::vector<Eigen::Vector3d> many(101, Eigen::Vector3d::Zero());
  r = mar.Fit(many, Eigen::Vector3d::UnitZ(), Eigen::Vector3d::Zero(), 1.0);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), Code::kResourceExhausted);
  MinAreaRectangle unconfigured;
  EXPECT_EQ(unconfigured.Fit(line, Eigen::Vector3d::UnitZ(), Eigen::Vector3d::Zero(), 1).status().code(),
            Code::kFailedPrecondition);
}

}  // namespace
}  // namespace seamhead::test_fit
