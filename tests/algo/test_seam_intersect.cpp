// Seams without a gap: plane ∩ plane (fillet) and cylinder ∩ cylinder (saddle) from primitives, inside a
// box and where both surfaces are seen; every sample checked against both surfaces, the spacing along
// the curve, and the degenerate cases (parallel planes or axes, wrong primitive types).
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <cstdio>
#include <vector>

#include "algo/seam_intersect.h"

#include "primitive_fixtures.h"

namespace seamhead::test_seam_intersect {
namespace {

Primitive Cylinder(const Eigen::Vector3d& axis, const Eigen::Vector3d& p, double r, int region) {
  Primitive s;
  s.type = Primitive::Type::kCylinder;
  s.axis_dir = axis.normalized();
  s.axis_point_mm = p;
  s.radius_mm = r;
  s.region = region;
  return s;
}

double CylinderDistance(const Primitive& c, const Eigen::Vector3d& p) {
  return (p - c.axis_point_mm).cross(c.axis_dir).norm() - c.radius_mm;
}

bool SeenExceptBand(const void*, const Eigen::Vector3d& p) {
  return !(p.y() > -10 && p.y() < 5);
}

TEST(SeamIntersect, FilletLineOfTwoPlanesInABoxWhereSeen) {
  // A floor z = 2 and a wall leaning 10 degrees off vertical, meeting along a line parallel to y.
  const Eigen::Vector3d wall_n =
      Eigen::AngleAxisd(10 * M_PI / 180, Eigen::Vector3d::UnitY()) * Eigen::Vector3d::UnitX();
  const Primitive floor = test::PlanePrimitive({0, 0, 1}, {30, 20, 2}, 1);
  const Primitive wall = test::PlanePrimitive(wall_n, {5, -40, 2}, 2);
  IntersectionCurve curve;
  ASSERT_TRUE(curve.Configure(limits::kMaxSeamPathPoints).ok());
  const Box3 roi{{-50, -60, -10}, {50, 60, 10}};
  IntersectionConfig c;
  ASSERT_TRUE(IntersectPlanesInBox(floor, wall, roi, {}, c, &curve).ok());
  ASSERT_EQ(curve.pieces().size(), 1u);
  EXPECT_EQ(curve.size(), 121);
  double worst = 0;
  for (const CurveSample& s : curve.all()) {
    worst = std::max({worst, std::abs(s.position_mm.z() - 2),
                      std::abs(wall_n.dot(s.position_mm - Eigen::Vector3d(5, 0, 2)))});
    EXPECT_NEAR(std::abs(s.tangent.y()), 1.0, 1e-12);
  }
  EXPECT_LT(worst, 1e-9);
  for (int i = 1; i < curve.size(); ++i)
    EXPECT_NEAR((curve.all()[i].position_mm - curve.all()[i - 1].position_mm).norm(), 1.0, 1e-9);
  // Not seen for y in (-10, 5): two pieces.
  ASSERT_TRUE(IntersectPlanesInBox(floor, wall, roi, {&SeenExceptBand, nullptr}, c, &curve).ok());
  ASSERT_EQ(curve.pieces().size(), 2u);
  EXPECT_EQ(curve.size(), 121 - 14);  // y = -9 .. 4 are not seen
  // A box the line misses: no seam, no error.
  ASSERT_TRUE(IntersectPlanesInBox(floor, wall, Box3{{-50, -60, 20}, {50, 60, 30}}, {}, c, &curve).ok());
  EXPECT_TRUE(curve.pieces().empty());
}

TEST(SeamIntersect, SaddleOfTwoCylindersIsOnBothSurfacesAtTheSpacing) {
  // Header r 60 along x; branch r 35 standing on it along z, its visible middle above the header.
  const Primitive header = Cylinder({1, 0, 0}, {0, 0, 0}, 60, 1),
                  branch = Cylinder({0, 0, 1}, {0, 0, 100}, 35, 2);
  IntersectionCurve curve;
  ASSERT_TRUE(curve.Configure(limits::kMaxSeamPathPoints).ok());
  const Box3 roi{{-200, -200, 0}, {200, 200, 200}};
  IntersectionConfig c;
  ASSERT_TRUE(IntersectCylindersInBox(header, branch, roi, {}, c, &curve).ok());
  ASSERT_EQ(curve.pieces().size(), 1u);
  EXPECT_TRUE(curve.pieces()[0].closed);
  // Reference length of the ring: x = 35 cos t, y = 35 sin t, z = sqrt(60^2 - y^2).
  double L = 0;
  for (int i = 0; i < 100000; ++i) {
    auto P = [](double t) {
      const double y = 35 * std::sin(t);
      return Eigen::Vector3d(35 * std::cos(t), y, std::sqrt(3600 - y * y));
    };
    L += (P(2 * M_PI * (i + 1) / 100000) - P(2 * M_PI * i / 100000)).norm();
  }
  double on = 0, smin = 1e9, smax = 0, tperp = 0;
  const auto pts = curve.all();
  for (int i = 0; i < curve.size(); ++i) {
    const Eigen::Vector3d& p = pts[i].position_mm;
    on = std::max({on, std::abs(CylinderDistance(header, p)), std::abs(CylinderDistance(branch, p))});
    EXPECT_GT(p.z(), 0);
    const double chord = (pts[(i + 1) % curve.size()].position_mm - p).norm();
    if (i + 1 < curve.size()) smin = std::min(smin, chord), smax = std::max(smax, chord);
    // The tangent is orthogonal to both surface normals.
    const Eigen::Vector3d nh = Eigen::Vector3d(0, p.y(), p.z()).normalized(),
                          nb = Eigen::Vector3d(p.x(), p.y(), 0).normalized();
    tperp = std::max({tperp, std::abs(pts[i].tangent.dot(nh)), std::abs(pts[i].tangent.dot(nb))});
  }
  std::printf(
      "saddle: %d samples on a %.3f mm ring, off the surfaces <= %.2g mm, chords [%.4f, %.4f] mm, "
      "tangent . normals <= %.2g\n",
      curve.size(), L, on, smin, smax, tperp);
  EXPECT_LT(on, 1e-9);
  EXPECT_NEAR(curve.size(), std::round(L), 1);
  EXPECT_GT(smin, 0.999);
  EXPECT_LE(smax, 1.0 + 1e-6);
  EXPECT_LT(tperp, 1e-4);

  // An oblique branch (45 degrees, axis offset 10 mm): still exactly on both.
  const Primitive oblique = Cylinder(Eigen::Vector3d(1, 0, 1), {70, 10, 70}, 25, 3);
  ASSERT_TRUE(IntersectCylindersInBox(header, oblique, roi, {}, c, &curve).ok());
  ASSERT_GE(curve.pieces().size(), 1u);
  on = 0;
  for (const CurveSample& s : curve.all())
    on = std::max({on, std::abs(CylinderDistance(header, s.position_mm)),
                   std::abs(CylinderDistance(oblique, s.position_mm))});
  EXPECT_LT(on, 1e-9);

  // Seen only where both point sets are near: half of the ring (x > 0) has surface points.
  std::vector<Eigen::Vector3d> a, b;
  for (int i = 0; i < 400; ++i) {
    const double t = -M_PI / 2 + M_PI * i / 399;
    a.emplace_back(35 * std::cos(t), 35 * std::sin(t), std::sqrt(3600 - std::pow(35 * std::sin(t), 2)) + 1);
    b.emplace_back(35 * std::cos(t) + 1, 35 * std::sin(t), std::sqrt(3600 - std::pow(35 * std::sin(t), 2)));
  }
  const NearBothPointSets near{a, b, 2.0};
  ASSERT_TRUE(IntersectCylindersInBox(header, branch, roi, near.predicate(), c, &curve).ok());
  ASSERT_EQ(curve.pieces().size(), 1u);
  EXPECT_FALSE(curve.pieces()[0].closed);
  for (const CurveSample& s : curve.all()) EXPECT_GT(s.position_mm.x(), -2);
  EXPECT_NEAR(curve.size(), L / 2, 8);
}

TEST(SeamIntersect, DegenerateInputsFailClearly) {
  IntersectionCurve curve;
  const Box3 roi{{-10, -10, -10}, {10, 10, 10}};
  const Primitive p1 = test::PlanePrimitive({0, 0, 1}, {0, 0, 0}, 4);
  const Primitive p2 = test::PlanePrimitive({0, 0.02, 1}, {0, 0, 5}, 7);
  EXPECT_EQ(IntersectPlanesInBox(p1, p2, roi, {}, {}, &curve).code(),
            Code::kInvalidArgument);  // not configured
  ASSERT_TRUE(curve.Configure(100).ok());
  Status s = IntersectPlanesInBox(p1, p2, roi, {}, {}, &curve);
  EXPECT_EQ(s.code(), Code::kInvalidArgument);
  EXPECT_STREQ(s.message(),
               "plane intersection: regions 4 and 7 are parallel within 1.15 deg (need >= 5 deg)");
  const Primitive c1 = Cylinder({1, 0, 0}, {0, 0, 0}, 60, 1), c2 = Cylinder({1, 0.01, 0}, {0, 0, 100}, 35, 2);
  s = IntersectCylindersInBox(c1, c2, roi, {}, {}, &curve);
  EXPECT_STREQ(s.message(),
               "cylinder intersection: axes of regions 1 and 2 are parallel within 0.57 deg (need >= 5 deg)");
  s = IntersectCylindersInBox(c1, p1, roi, {}, {}, &curve);
  EXPECT_STREQ(s.message(), "cylinder intersection: regions 1 and 4 are a cylinder and a plane");
  EXPECT_EQ(IntersectPlanes(p1, c1).status().code(), Code::kInvalidArgument);
  EXPECT_EQ(IntersectPlanesInBox(p1, test::PlanePrimitive({1, 0, 0}, {0, 0, 0}, 2), Box3{}, {}, {}, &curve).code(),
            Code::kInvalidArgument);  // empty box
  // A line longer than the output holds.
  s = IntersectPlanesInBox(p1, test::PlanePrimitive({1, 0, 0}, {0, 0, 0}, 2), Box3{{-1, -500, -1}, {1, 500, 1}}, {}, {},
                           &curve);
  EXPECT_EQ(s.code(), Code::kResourceExhausted);
  EXPECT_STREQ(s.message(), "intersection: more than 100 samples; raise the spacing or shrink the box");
}

}  // namespace
}  // namespace seamhead::test_seam_intersect
