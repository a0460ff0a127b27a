// The seam evaluation against the scenes' true seams (tools/sim_eval.h): the
// sampled true curves lie on the geometry, and synthetic measured seams (the
// true curve offset by a known amount, split, bridged over a shadow, or far
// from any seam) give the distances, coverage, tangent and gap errors,
// pieces and bridged points they were built with.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "firmware/targets/sim/sim_files.h"
#include "hal/sim/sim_head.h"
#include "tools/sim_eval.h"

#include "sim_fixtures.h"

namespace seamhead::test_sim_eval_seams {
namespace {


// A measured seam through the given true samples [first, last) every `every`
// samples, moved by `offset` (robot frame), with the true tangent and the
// true width + gap_bias as gap.
void AddSeam(const tools::TrueSeamCurve& c, int first, int last, int every, const Eigen::Vector3d& offset,
             double gap_bias, SeamSet* set, SeamType type = SeamType::kButt) {
  const int n = (last - first + every - 1) / every;
  Seam* s = set->Append(n);
  ASSERT_NE(s, nullptr);
  s->type = type;
  std::span<SeamPathPoint> pts = set->points(*s);
  for (int k = 0; k < n; ++k) {
    const tools::TrueSeamCurve::Sample& t = c.samples[first + k * every];
    pts[k].position_mm = t.position_mm + offset;
    pts[k].tangent = k % 2 ? Eigen::Vector3d(-t.tangent) : t.tangent;  // the sign does not matter
    pts[k].gap_mm = t.width_mm + gap_bias;
  }
}

TEST(SimEvalSeams, TrueCurvesLieOnTheGeometry) {
  // s_seam: the gap centre on the plate, 0.25 mm apart, widening 1 -> 2 mm.
  const sim::Scene s = test::ReferenceScene("s_seam");
  const tools::TrueSeamCurve c = tools::SampleTrueSeam(s, 0);
  ASSERT_GT(c.samples.size(), 1000u);
  EXPECT_NEAR(c.step_mm, 0.25, 0.001);
  // Arc length of x = 26 sin(2 pi y / 250) over one period, by a fine sum.
  double length = 0;
  for (int i = 0; i < 100000; ++i) {
    const double y = -125 + 250.0 * (i + 0.5) / 100000;
    const double slope = 26 * 2 * M_PI / 250 * std::cos(2 * M_PI * y / 250);
    length += 250.0 / 100000 * std::sqrt(1 + slope * slope);
  }
  EXPECT_NEAR(c.length_mm, length, 0.01);
  EXPECT_NEAR(c.samples.front().width_mm, 1.0, 1e-9);
  EXPECT_NEAR(c.samples.back().width_mm, 2.0, 1e-9);
  const sim::Primitive& plate = s.object(0);
  for (std::size_t i = 0; i < c.samples.size(); i += 37) {
    const Eigen::Vector3d local = plate.pose.inverse() * c.samples[i].position_mm;
    EXPECT_NEAR(local.z(), 0, 1e-9);
    EXPECT_NEAR(local.x(), plate.GapCentreX(local.y()), 1e-9);
    if (i > 0) {
      EXPECT_NEAR((c.samples[i].position_mm - c.samples[i - 1].position_mm).norm(), c.step_mm, 1e-3);
    }
  }
  EXPECT_FALSE(c.samples.back().link);

  // pipe_butt: the closed ring on the outer surface at x = 10.
  const tools::TrueSeamCurve ring = tools::SampleTrueSeam(test::ReferenceScene("pipe_butt"), 0);
  EXPECT_NEAR(ring.length_mm, 2 * M_PI * 55, 0.01);
  EXPECT_TRUE(ring.samples.back().link);
  for (const auto& p : ring.samples) {
    EXPECT_NEAR(p.position_mm.x(), 10, 1e-9);
    EXPECT_NEAR(std::hypot(p.position_mm.y(), p.position_mm.z() + 40), 55, 1e-9);
    EXPECT_NEAR(p.width_mm, 1.5, 1e-12);
  }

  // saddle: every sample on both cylinders (header r 60 along x, branch r 35 along y).
  const tools::TrueSeamCurve sad = tools::SampleTrueSeam(test::ReferenceScene("saddle"), 0);
  ASSERT_GT(sad.samples.size(), 500u);
  EXPECT_TRUE(sad.samples.back().link);  // closed
  EXPECT_TRUE(std::isnan(sad.samples[0].width_mm));
  for (const auto& p : sad.samples) {
    const Eigen::Vector3d q = p.position_mm;
    EXPECT_NEAR(std::hypot(q.y() + 40, q.z() + 40), 60, 1e-6);
    EXPECT_NEAR(std::hypot(q.x(), q.z() + 40), 35, 1e-6);
    EXPECT_GT(q.y(), -40);  // the branch side of the header
  }
  EXPECT_GT(sad.length_mm, 2 * M_PI * 35);
  EXPECT_LT(sad.length_mm, 2 * M_PI * 35 * 1.3);

  // fillet: the corner line, 300 mm.
  const tools::TrueSeamCurve line = tools::SampleTrueSeam(test::ReferenceScene("fillet"), 0);
  EXPECT_NEAR(line.length_mm, 300, 1e-9);
  EXPECT_EQ(line.samples.size(), 1201u);
}

TEST(SimEvalSeams, OffsetCurveGivesItsDistanceAndFullCoverage) {
  const sim::RigConfig rig = test::QuarterRig();
  sim::SimHead head;
  ASSERT_TRUE(head.Configure(rig, test::ReferenceScene("s_seam")).ok());
  const tools::TrueSeamCurve c = tools::SampleTrueSeam(head.scene(), 0, 0.25, &head);
  int visible = 0;
  for (const auto& p : c.samples) visible += p.visible;
  EXPECT_GT(visible, 0.95 * c.samples.size());  // the whole S is in view and lit
  // 0.5 mm along the plate normal (perpendicular to the curve), a point every 1 mm, gap 0.2 mm too wide.
  SeamSet set;
  ASSERT_TRUE(set.Configure().ok());
  const Eigen::Vector3d normal = head.scene().object(0).pose.linear().col(2);
  AddSeam(c, 0, static_cast<int>(c.samples.size()), 4, 0.5 * normal, 0.2, &set);
  // A false seam: the same curve 60 mm beside it, and a seam type of its own.
  AddSeam(c, 0, 400, 4, Eigen::Vector3d(60, 0, 0), 0, &set, SeamType::kLap);
  const tools::SeamReport r = tools::EvaluateSeams(head, set);
  EXPECT_EQ(r.measured_seams, 2);
  EXPECT_EQ(r.false_seams, 1);
  EXPECT_EQ(r.unassigned_points, 100);
  ASSERT_EQ(r.seams.size(), 1u);
  const fw::Json& j = r.seams[0];
  EXPECT_EQ(j["type"], "butt");
  EXPECT_EQ(j["source"], "gap_of");
  EXPECT_NEAR(j["true_length_mm"].get<double>(), c.length_mm, 1e-9);
  EXPECT_NEAR(j["visible_length_mm"].get<double>(), visible * c.step_mm,
              3 * c.step_mm);  // segments between them
  EXPECT_EQ(j["points"].get<int>(), static_cast<int>((c.samples.size() + 3) / 4));
  EXPECT_NEAR(j["mean_dist_mm"].get<double>(), 0.5, 1e-3);
  EXPECT_NEAR(j["max_dist_mm"].get<double>(), 0.5, 1e-3);
  EXPECT_NEAR(j["coverage"].get<double>(), 1.0, 1e-9);
  EXPECT_LT(j["tangent_error_deg"]["mean"].get<double>(), 0.2);
  EXPECT_LT(j["tangent_error_deg"]["p95"].get<double>(), 0.3);
  EXPECT_NEAR(j["gap_error_mm"]["mean"].get<double>(), 0.2, 1e-3);
  EXPECT_NEAR(j["gap_error_mm"]["p95"].get<double>(), 0.2, 1e-3);
  EXPECT_EQ(j["pieces"].get<int>(), 1);
  EXPECT_EQ(j["per_piece"][0]["seam"].get<int>(), 0);
  EXPECT_NEAR(j["per_piece"][0]["coverage"].get<double>(), 1.0, 1e-9);
  EXPECT_EQ(j["bridged_points"].get<int>(), 0);

  // 2 mm beside the curve in the plate: no sample within 1.5 mm, no coverage; distance 2.
  SeamSet beside;
  ASSERT_TRUE(beside.Configure().ok());
  const sim::Primitive& plate = head.scene().object(0);
  const Eigen::Vector3d across = plate.pose.linear() * Eigen::Vector3d(1, 0, 0);
  AddSeam(c, 500, 600, 4, 2.0 * across, 0, &beside);  // near y = 0: across the curve is 33 degrees off x
  const fw::Json b = tools::EvaluateSeams(head, beside).seams[0];
  EXPECT_NEAR(b["mean_dist_mm"].get<double>(), 2.0 * std::cos(std::atan(26 * 2 * M_PI / 250)), 0.05);
  EXPECT_NEAR(b["coverage"].get<double>(), 0.0, 1e-9);
}

TEST(SimEvalSeams, ShadowedMiddleIsBridgedAndPiecesAddUp) {
  const sim::RigConfig rig = test::QuarterRig();
  sim::SimHead head;
  ASSERT_TRUE(head.Configure(rig, test::ReferenceScene("s_seam_shadow")).ok());
  const tools::TrueSeamCurve c = tools::SampleTrueSeam(head.scene(), 0, 0.25, &head);
  const int n = static_cast<int>(c.samples.size());
  // The bar's shadow: the longest run of invisible samples, in the middle,
  // about a quarter of the seam (the plate's ends lose a sample or two: a
  // gap edge there lies beyond the plate).
  int first_dark = -1, last_dark = -1, dark = 0;
  for (int i = 0, start = -1; i <= n; ++i) {
    if (i < n && !c.samples[i].visible) {
      if (start < 0) start = i;
      ++dark;
    } else if (start >= 0) {
      if (i - start > last_dark - first_dark + 1) {
        first_dark = start;
        last_dark = i - 1;
      }
      start = -1;
    }
  }
  ASSERT_GT(first_dark, 0);
  const int run = last_dark - first_dark + 1;
  EXPECT_NEAR(static_cast<double>(run) / n, 0.25, 0.05);
  EXPECT_NEAR(0.5 * (first_dark + last_dark) / n, 0.5, 0.06);
  EXPECT_LT(dark - run, 10);

  // The whole curve measured: full coverage of the visible part, the shadowed points bridged.
  SeamSet whole;
  ASSERT_TRUE(whole.Configure().ok());
  AddSeam(c, 0, n, 4, Eigen::Vector3d::Zero(), 0, &whole);
  const fw::Json w = tools::EvaluateSeams(head, whole).seams[0];
  EXPECT_NEAR(w["coverage"].get<double>(), 1.0, 1e-9);
  EXPECT_NEAR(w["mean_dist_mm"].get<double>(), 0.0, 1e-6);
  EXPECT_NEAR(w["visible_length_mm"].get<double>(), (n - dark) * c.step_mm, 4 * c.step_mm);
  // Bridged: samples more than 2 mm (8 samples) inside the shadow.
  const int inner = run - 2 * 8;
  EXPECT_NEAR(w["bridged_points"].get<double>(), inner / 4.0, 3);

  // Two pieces, one on each side of the shadow: their coverages add up to 1, nothing bridged.
  SeamSet split;
  ASSERT_TRUE(split.Configure().ok());
  AddSeam(c, 0, first_dark, 2, Eigen::Vector3d::Zero(), 0, &split);
  AddSeam(c, last_dark + 1, n, 2, Eigen::Vector3d::Zero(), 0, &split);
  const fw::Json s = tools::EvaluateSeams(head, split).seams[0];
  EXPECT_EQ(s["pieces"].get<int>(), 2);
  EXPECT_NEAR(s["coverage"].get<double>(), 1.0, 0.01);
  EXPECT_NEAR(s["per_piece"][0]["coverage"].get<double>() + s["per_piece"][1]["coverage"].get<double>(), 1.0,
              0.01);
  EXPECT_EQ(s["bridged_points"].get<int>(), 0);
}

TEST(SimEvalSeams, SceneWithoutTrueSeamsGivesAnEmptyList) {
  const sim::RigConfig rig = test::QuarterRig();
  sim::SimHead head;
  ASSERT_TRUE(head.Configure(rig, test::ReferenceScene("plate")).ok());
  SeamSet set;
  ASSERT_TRUE(set.Configure().ok());
  Seam* s = set.Append(3);
  ASSERT_NE(s, nullptr);
  const tools::SeamReport r = tools::EvaluateSeams(head, set);
  EXPECT_TRUE(r.seams.is_array());
  EXPECT_TRUE(r.seams.empty());
  EXPECT_EQ(r.false_seams, 1);
  EXPECT_EQ(r.unassigned_points, 3);
  const fw::Json j = tools::SeamReportJson(r);
  EXPECT_TRUE(j["true_seams"].empty());
  EXPECT_EQ(j["false_seams"].get<int>(), 1);
}

TEST(SimEvalSeams, VisibilityOfTheOtherScenes) {
  // Every scene's seam is in view and lit over most of its length (the
  // saddle and the ring: their upper part).
  const sim::RigConfig rig = test::QuarterRig();
  struct Expect {
    const char* scene;
    double min_visible, max_visible;  // fractions of the true length
  };
  for (const Expect& e : {Expect{"fillet", 0.9, 1.0}, Expect{"lap", 0.9, 1.0}, Expect{"pipe_butt", 0.3, 0.6},
                          Expect{"saddle", 0.25, 0.6}}) {
    sim::SimHead head;
    ASSERT_TRUE(head.Configure(rig, test::ReferenceScene(e.scene)).ok());
    const tools::TrueSeamCurve c = tools::SampleTrueSeam(head.scene(), 0, 0.25, &head);
    int visible = 0;
    for (const auto& p : c.samples) visible += p.visible;
    const double f = static_cast<double>(visible) / c.samples.size();
    EXPECT_GE(f, e.min_visible) << e.scene;
    EXPECT_LE(f, e.max_visible) << e.scene;
  }
}

}  // namespace
}  // namespace seamhead::test_sim_eval_seams
