// Gaps in the simulated scene (butt seams) and the scenes' true seams: the gap
// is measured perpendicular to its curve, rays pass through it to what lies
// behind, it renders dark with its true width (pixels at its edges integrate
// over their area), and the scene files with seams load; bad gap and seam keys
// are refused with one line naming the key.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <vector>

#include "firmware/targets/sim/sim_files.h"
#include "hal/sim/sim_head.h"
#include "sim_fixtures.h"
#include "test_util.h"

namespace seamhead::test_sim_gaps {
namespace {

using test::Contains;

// The S-shaped gap of config/scenes/s_seam.yaml.
sim::Primitive SPlate() {
  sim::Primitive p;
  p.type = sim::Primitive::Type::kPlane;
  p.size = Eigen::Vector3d(420, 250, 0);
  p.gap.enabled = true;
  p.gap.amplitude_mm = 26;
  p.gap.period_mm = 250;
  p.gap.width_start_mm = 1.0;
  p.gap.width_end_mm = 2.0;
  return p;
}

TEST(SimGap, WidthIsPerpendicularToTheCurve) {
  const sim::Primitive p = SPlate();
  for (double y0 = -120; y0 <= 120; y0 += 7.5) {
    const double w = p.GapWidthAt(y0);
    EXPECT_NEAR(w, 1.0 + (y0 + 125) / 250, 1e-12);
    // Across the curve at y0: unit normal (1, -slope) in the plane.
    const Eigen::Vector2d n = Eigen::Vector2d(1, -p.GapSlope(y0)).normalized();
    const Eigen::Vector2d c(p.GapCentreX(y0), y0);
    for (double d : {-0.5 * w - 0.02, -0.5 * w + 0.02, 0.0, 0.5 * w - 0.02, 0.5 * w + 0.02, 1.9}) {
      const Eigen::Vector2d q = c + d * n;
      double dist = 0;
      EXPECT_NEAR(p.GapNearestY(q.x(), q.y(), &dist), y0, 1e-6) << "y0 " << y0 << " d " << d;
      EXPECT_NEAR(dist, std::abs(d), 1e-6);
      EXPECT_EQ(p.InGap(Eigen::Vector3d(q.x(), q.y(), 0)), std::abs(d) < 0.5 * w)
          << "y0 " << y0 << " d " << d;
    }
  }
  // Far from the curve: never in the gap, edge distance at least 2 mm.
  EXPECT_FALSE(p.InGap(Eigen::Vector3d(100, 0, 0)));
  EXPECT_GE(p.GapEdgeDistance(Eigen::Vector3d(-150, 30, 0)), 2.0);
  // 3 mm along x at the steepest part (the inflection, slope 26 * 2 pi / 250): 3 cos(atan(slope)) across.
  const double slope = 26 * 2 * M_PI / 250;
  EXPECT_NEAR(p.GapEdgeDistance(Eigen::Vector3d(3, 0, 0)), 3 / std::sqrt(1 + slope * slope) - 0.75, 5e-3);
}

TEST(SimGap, RaysPassThroughTheGapToTheBacking) {
  const sim::Scene s = test::ReferenceScene("s_seam");
  ASSERT_EQ(s.size(), 2);
  const sim::Primitive& plate = s.object(0);
  const Eigen::Vector3d n = plate.pose.linear().col(2);
  for (double y : {-100.0, -30.0, 0.0, 55.0, 110.0}) {
    const Eigen::Vector3d centre = plate.pose * Eigen::Vector3d(plate.GapCentreX(y), y, 0);
    const Eigen::Vector3d beside = plate.pose * Eigen::Vector3d(plate.GapCentreX(y) + 2.0, y, 0);
    sim::Hit hit;
    ASSERT_TRUE(s.Intersect(centre + 300 * n, -n, 1e-6, 1e6, &hit));
    EXPECT_EQ(hit.object, 1) << "y " << y;  // the dark backing
    EXPECT_NEAR(hit.t, 304, 1e-2);
    ASSERT_TRUE(s.Intersect(beside + 300 * n, -n, 1e-6, 1e6, &hit));
    EXPECT_EQ(hit.object, 0) << "y " << y;
    EXPECT_NEAR(hit.t, 300, 1e-6);
    // Within 1.2 mm (at t = 300) of an edge: the centre (half width <= 1 mm), not 5 mm beside.
    EXPECT_TRUE(s.NearGap(centre + 300 * n, -n, 1e6, 0.004));
    const Eigen::Vector3d far = plate.pose * Eigen::Vector3d(plate.GapCentreX(y) + 5.0, y, 0);
    EXPECT_FALSE(s.NearGap(far + 300 * n, -n, 1e6, 0.004));
    // A margin wider than the quick rejection's 2 mm (a coarse camera): 2 mm beside is near, 12 mm is not.
    const Eigen::Vector3d far12 = plate.pose * Eigen::Vector3d(plate.GapCentreX(y) + 12.0, y, 0);
    EXPECT_TRUE(s.NearGap(beside + 300 * n, -n, 1e6, 0.01));
    EXPECT_FALSE(s.NearGap(far12 + 300 * n, -n, 1e6, 0.01));
  }
}

TEST(SimGap, CylinderRingOpensOntoTheFarWall) {
  const sim::Scene s = test::ReferenceScene("pipe_butt");
  ASSERT_EQ(s.size(), 2);
  sim::Hit hit;
  // From the left camera through the ring at robot x = 10, y = 20: the inside of the far wall.
  const double h = std::sqrt(55.0 * 55.0 - 20.0 * 20.0);
  const Eigen::Vector3d cam(-75, 20, 600), top(10, 20, -40 + h);
  ASSERT_TRUE(s.Intersect(cam, (top - cam).normalized(), 1e-6, 1e6, &hit));
  EXPECT_EQ(hit.object, 1);
  EXPECT_GT(hit.t, (top - cam).norm() + 50);
  EXPECT_GT(hit.normal.z(), 0.5);  // faces the ray: the inner side of the bottom
  // Straight down in the ring's plane the ray passes both walls (the ring goes all round).
  ASSERT_TRUE(s.Intersect(Eigen::Vector3d(10, 20, 600), Eigen::Vector3d(0, 0, -1), 1e-6, 1e6, &hit));
  EXPECT_EQ(hit.object, 0);
  // 1 mm beside the ring: the pipe's outside.
  ASSERT_TRUE(s.Intersect(Eigen::Vector3d(11, 20, 600), Eigen::Vector3d(0, 0, -1), 1e-6, 1e6, &hit));
  EXPECT_EQ(hit.object, 1);
  EXPECT_NEAR(hit.t, 600 + 40 - h, 1e-6);
  EXPECT_TRUE(s.object(1).InGap(Eigen::Vector3d(0, 55, 10.7)));
  EXPECT_FALSE(s.object(1).InGap(Eigen::Vector3d(0, 55, 10.8)));
}

TEST(SimGap, SceneFilesCarryTheirTrueSeams) {
  using T = sim::SeamTruth;
  struct Expect {
    const char* scene;
    T::Type type;
    T::Source source;
  };
  for (const Expect& e :
       {Expect{"s_seam", T::Type::kButt, T::Source::kGapOf},
        Expect{"s_seam_shadow", T::Type::kButt, T::Source::kGapOf},
        Expect{"pipe_butt", T::Type::kButt, T::Source::kGapOf},
        Expect{"fillet", T::Type::kFillet, T::Source::kLine}, Expect{"lap", T::Type::kLap, T::Source::kLine},
        Expect{"saddle", T::Type::kSaddle, T::Source::kIntersection}}) {
    const sim::Scene s = test::ReferenceScene(e.scene);
    ASSERT_EQ(s.seam_count(), 1) << e.scene;
    EXPECT_EQ(s.seam(0).type, e.type) << e.scene;
    EXPECT_EQ(s.seam(0).source, e.source) << e.scene;
  }
  EXPECT_EQ(test::ReferenceScene("saddle").seam(0).object, 1);
  EXPECT_EQ(test::ReferenceScene("saddle").seam(0).other, 2);
  EXPECT_EQ(test::ReferenceScene("plate").seam_count(), 0);
  EXPECT_FALSE(test::ReferenceScene("plate").has_gaps());
  EXPECT_TRUE(test::ReferenceScene("pipe_butt").has_gaps());
  const sim::Scene shadow = test::ReferenceScene("s_seam_shadow");
  EXPECT_NEAR(shadow.object(0).gap.width_end_mm, 2.0, 1e-12);
  EXPECT_EQ(shadow.object(2).type, sim::Primitive::Type::kBox);
}

TEST(SimGap, BadGapAndSeamKeysNameTheKey) {
  const std::string dir = test::TempDir("gaps");
  const std::string plate =
      "objects:\n  - type: plane\n    size_mm: [400, 250]\n    position_mm: [0, 0, 0]\n";
  const std::string pipe =
      "  - type: cylinder\n    radius_mm: 50\n    length_mm: 300\n    position_mm: [0, 0, -50]\n";
  const std::vector<std::pair<std::string, std::string>> cases = {
      {plate + "    gap: {width_mm: 0}\n", "objects[0].gap.width_mm"},
      {plate + "    gap: {width_start_mm: 1, width_end_mm: 30}\n", "objects[0].gap.width_end_mm"},
      {plate + "    gap: {width_mm: 1, amplitude_mm: 30}\n", "objects[0].gap.period_mm"},
      {plate + "    gap: {width_mm: 1, amplitude_mm: 30, period_mm: 20}\n", "objects[0].gap.period_mm"},
      {plate + "    gap: {width_mm: 1, amplitude_mm: 250, period_mm: 400}\n", "objects[0].gap.amplitude_mm"},
      {plate + "    gap: {width_mm: 1, z_mm: 3}\n", "objects[0].gap.z_mm"},
      {"objects:\n  - type: plane\n    position_mm: [0, 0, 0]\n    gap: {width_mm: 1}\n", "objects[0].gap"},
      {"objects:\n  - type: box\n    size_mm: [1, 2, 3]\n    position_mm: [0, 0, 0]\n    gap: {width_mm: "
       "1}\n",
       "objects[0].gap"},
      {"objects:\n" + pipe + "    gap: {width_mm: 2, z_mm: 150}\n", "objects[0].gap.z_mm"},
      {"objects:\n" + pipe + "    gap: {width_mm: 2, amplitude_mm: 3}\n", "objects[0].gap.amplitude_mm"},
      {plate + "seams:\n  - {type: spot, gap_of: 0}\n", "seams[0].type"},
      {plate + "seams:\n  - {type: butt, gap_of: 0}\n", "seams[0].gap_of"},
      {plate + "    gap: {width_mm: 1}\nseams:\n  - {type: butt, gap_of: 3}\n", "seams[0].gap_of"},
      {plate + "seams:\n  - {type: fillet}\n", "seams[0]"},
      {plate + "seams:\n  - {type: fillet, gap_of: 0, line: {from_mm: [0, 0, 0], to_mm: [0, 9, 0]}}\n",
       "seams[0]"},
      {plate + "seams:\n  - {type: lap, line: {from_mm: [0, 0, 0], to_mm: [0, 0.5, 0]}}\n",
       "seams[0].line.to_mm"},
      {plate + "seams:\n  - {type: lap, line: {from_mm: [0, 0, 0]}}\n", "seams[0].line.to_mm"},
      {plate + pipe + "seams:\n  - {type: saddle, intersection: [0, 1]}\n", "seams[0].intersection"},
      {plate + pipe + "seams:\n  - {type: saddle, intersection: [1, 1]}\n", "seams[0].intersection"},
      {plate + pipe + "seams:\n  - {type: saddle, intersection: [1, 2.5]}\n", "seams[0].intersection"},
      {plate + "seams: {type: butt}\n", "seams"},
  };
  int i = 0;
  for (const auto& [text, key] : cases) {
    char name[32];
    std::snprintf(name, sizeof name, "s%d.yaml", i++);
    const std::string p = test::WriteFile(dir, name, text);
    auto r = fw::LoadScene(p);
    ASSERT_FALSE(r.ok()) << text;
    const std::string msg = r.status().message();
    EXPECT_TRUE(Contains(msg, p)) << msg;
    EXPECT_TRUE(Contains(msg, "'" + key + "'")) << key << " / " << msg;
    EXPECT_EQ(msg.find('\n'), std::string::npos) << msg;
  }
  // A good one: a straight gap (amplitude 0), a ring, all three sources.
  const std::string good = plate + "    gap: {width_mm: 1.5, offset_mm: 20}\n" + pipe +
                           "    gap: {width_mm: 2, z_mm: -30}\n" + pipe +
                           "    rotation_deg: [90, 0, 0]\n"
                           "seams:\n  - {type: butt, gap_of: 0}\n  - {type: butt, gap_of: 1}\n"
                           "  - {type: fillet, line: {from_mm: [0, 0, 0], to_mm: [0, 9, 0]}}\n"
                           "  - {type: saddle, intersection: [1, 2]}\n";
  auto r = fw::LoadScene(test::WriteFile(dir, "good.yaml", good));
  ASSERT_TRUE(r.ok()) << r.status().message();
  EXPECT_EQ(r->seam_count(), 4);
  EXPECT_NEAR(r->object(0).GapCentreX(33), 20, 1e-12);
  EXPECT_NEAR(r->object(1).gap.z_mm, -30, 1e-12);
}

// The uniformly lit left image of a scene through the quarter rig.
Image<std::uint8_t> UniformLeft(sim::SimHead& head, const sim::RigConfig& rig, const sim::Scene& scene) {
  Image<std::uint8_t> img;
  img.Allocate(rig.left.width, rig.left.height);
  EXPECT_TRUE(head.Configure(rig, scene).ok());
  Image<std::uint8_t> pattern;
  pattern.Allocate(rig.projector.width, rig.projector.height);
  std::memset(pattern.data(), 255, pattern.size());
  const std::vector<Gray8> views = {pattern.view()};
  hal::SteadyClock clock;
  EXPECT_TRUE(head.projector().LoadPatterns(views).ok());
  EXPECT_TRUE(head.camera().Start().ok());
  EXPECT_TRUE(head.projector().Select(hal::Illumination::kUniform).ok());
  EXPECT_TRUE(head.camera_trigger().Pulse(clock, 10).ok());
  Result<hal::StereoFrame> f = head.camera().Acquire(clock.DeadlineIn(0));
  EXPECT_TRUE(f.ok());
  if (!f.ok()) return img;
  for (int y = 0; y < f->left.height; ++y) std::memcpy(img.view().row(y), f->left.row(y), f->left.width);
  EXPECT_TRUE(head.camera().Release(*f).ok());
  return img;
}

TEST(SimGap, RendersDarkWithItsTrueWidth) {
  // A straight 6 mm gap along y (4 px at the quarter rig's 400 px focal
  // length) in a tilted plate over a black backing: summed over a row, the
  // missing light gives the gap's width in px to a fraction of a pixel,
  // because pixels at the gap's edges integrate over their area.
  const sim::RigConfig rig = test::QuarterRig();
  sim::Scene scene;
  sim::Primitive plate;
  plate.type = sim::Primitive::Type::kPlane;
  plate.size = Eigen::Vector3d(400, 300, 0);
  plate.pose.linear() = Eigen::AngleAxisd(12 * M_PI / 180, Eigen::Vector3d::UnitX()).toRotationMatrix();
  plate.material = {0.45, 0.3, 300};
  plate.gap.enabled = true;
  plate.gap.offset_mm = 10.3;
  plate.gap.width_start_mm = plate.gap.width_end_mm = 6.0;
  sim::Primitive backing = plate;
  backing.gap = sim::Gap();
  backing.size = Eigen::Vector3d(600, 500, 0);
  backing.pose.translation() = -5.0 * plate.pose.linear().col(2);
  backing.material = {0.0, 0.0, 20};
  ASSERT_TRUE(scene.Add(plate).ok());
  ASSERT_TRUE(scene.Add(backing).ok());
  sim::SimHead head;
  const Image<std::uint8_t> img = UniformLeft(head, rig, scene);
  const Eigen::Isometry3d left_from_robot = (rig.robot_from_head * rig.head_from_left).inverse();
  const auto project = [&](double x, double y) {
    return rig.left.Project(left_from_robot * (plate.pose * Eigen::Vector3d(x, y, 0)));
  };
  const double dark = rig.radiometry.dark_dn;
  double sum_measured = 0, sum_expected = 0;
  int rows = 0;
  for (double y = -80; y <= 80; y += 1.5) {
    const Eigen::Vector2d c = project(10.3, y);
    const double expected = std::abs(project(13.3, y).x() - project(7.3, y).x());
    const int u = static_cast<int>(std::lround(c.x())), v = static_cast<int>(std::lround(c.y()));
    ASSERT_TRUE(u > 20 && u < rig.left.width - 20 && v >= 0 && v < rig.left.height);
    const auto at = [&](int x) { return static_cast<double>(img.view().at(x, v)); };
    double lit = 0;
    for (int k = 8; k <= 14; ++k) lit += (at(u - k) + at(u + k)) / 14;
    double missing = 0, darkest = 255;
    for (int x = u - 7; x <= u + 7; ++x) {
      missing += (lit - at(x)) / (lit - dark);
      darkest = std::min(darkest, at(x));
    }
    EXPECT_LT(darkest, dark + 0.15 * (lit - dark)) << "row " << v;
    EXPECT_NEAR(missing, expected, 0.6) << "row " << v;
    sum_measured += missing;
    sum_expected += expected;
    ++rows;
  }
  EXPECT_NEAR(sum_measured / rows, sum_expected / rows, 0.15);
  EXPECT_NEAR(sum_expected / rows, 4.0, 0.3);
}

}  // namespace
}  // namespace seamhead::test_sim_gaps
