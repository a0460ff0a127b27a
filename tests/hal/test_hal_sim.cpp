// The simulated head behaves like hardware: frames only on trigger, sequence
// numbers and timestamps, the projector's selection shows, truth is right.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>

#include "firmware/config/config_files.h"
#include "firmware/targets/sim/sim_files.h"
#include "tools/calibration_files.h"
#include "hal/sim/sim_head.h"

#include "sim_fixtures.h"

namespace seamhead::test_hal_sim {
namespace {


// Copies a borrowed pair into test images and gives it back.
Result<hal::FrameInfo> Take(hal::StereoCamera& cam, Image<std::uint8_t>* l, Image<std::uint8_t>* r) {
  hal::SteadyClock clock;
  Result<hal::StereoFrame> f = cam.Acquire(clock.DeadlineIn(0));
  if (!f.ok()) return f.status();
  for (int y = 0; y < f->left.height; ++y) {
    std::memcpy(l->view().row(y), f->left.row(y), f->left.width);
    std::memcpy(r->view().row(y), f->right.row(y), f->right.width);
  }
  SH_TRY(cam.Release(*f));
  return f->info;
}

struct Bench {
  sim::SimHead head;
  hal::SteadyClock clock;
  Image<std::uint8_t> l, r;
  std::vector<Image<std::uint8_t>> patterns;
  void Setup(const sim::RigConfig& rig, const sim::Scene& scene) {
    ASSERT_TRUE(head.Configure(rig, scene).ok());
    l.Allocate(rig.left.width, rig.left.height);
    r.Allocate(rig.left.width, rig.left.height);
    patterns.resize(2);
    std::vector<Gray8> views;
    for (int i = 0; i < 2; ++i) {
      patterns[i].Allocate(rig.projector.width, rig.projector.height);
      for (int y = 0; y < rig.projector.height; ++y)
        for (int x = 0; x < rig.projector.width; ++x)
          patterns[i].view().at(x, y) = ((x / 16) % 2 == i) ? 255 : 0;
      views.push_back(patterns[i].view());
    }
    ASSERT_TRUE(head.projector().LoadPatterns(views).ok());
  }
  double Mean(const Image<std::uint8_t>& img) {
    double s = 0;
    for (std::size_t i = 0; i < img.size(); ++i) s += img.data()[i];
    return s / img.size();
  }
};

TEST(SimHead, FramesOnlyOnTriggerWithSequenceAndTimestamp) {
  Bench b;
  b.Setup(test::QuarterRig(), test::ReferenceScene("plate"));
  hal::StereoCamera& cam = b.head.camera();
  // Trigger before Start: the sensor is not armed, nothing is exposed.
  ASSERT_TRUE(b.head.camera_trigger().Pulse(b.clock, 10).ok());
  EXPECT_EQ(b.head.ignored_triggers(), 1u);
  ASSERT_TRUE(cam.Start().ok());
  auto none = Take(cam, &b.l, &b.r);
  EXPECT_EQ(none.status().code(), Code::kDeadlineExceeded);
  ASSERT_TRUE(b.head.projector().Select(hal::Illumination::kUniform).ok());
  std::uint32_t seq[3];
  std::uint64_t ts[3];
  for (int i = 0; i < 3; ++i) {
    ASSERT_TRUE(b.head.camera_trigger().Pulse(b.clock, 10).ok());
    auto info = Take(cam, &b.l, &b.r);
    ASSERT_TRUE(info.ok()) << info.status().message();
    seq[i] = info->sequence;
    ts[i] = info->timestamp_ns;
  }
  EXPECT_EQ(seq[1], seq[0] + 1);
  EXPECT_EQ(seq[2], seq[1] + 1);
  EXPECT_NEAR(static_cast<double>(ts[2] - ts[1]), 8.333e6, 1e3);
  // Holding the line high is one edge, one frame.
  ASSERT_TRUE(b.head.camera_trigger().SetState(true).ok());
  ASSERT_TRUE(b.head.camera_trigger().SetState(true).ok());
  ASSERT_TRUE(b.head.camera_trigger().SetState(false).ok());
  EXPECT_TRUE(Take(cam, &b.l, &b.r).ok());
  EXPECT_FALSE(Take(cam, &b.l, &b.r).ok());
}

TEST(SimHead, LendsItsBuffersAndLosesTheOldestWhenFull) {
  Bench b;
  b.Setup(test::QuarterRig(), test::ReferenceScene("plate"));
  hal::StereoCamera& cam = b.head.camera();
  ASSERT_TRUE(cam.Start().ok());
  ASSERT_TRUE(b.head.projector().Select(hal::Illumination::kUniform).ok());
  for (int i = 0; i < 4; ++i) ASSERT_TRUE(b.head.camera_trigger().Pulse(b.clock, 10).ok());
  auto lent = cam.Acquire(b.clock.DeadlineIn(0));
  ASSERT_TRUE(lent.ok()) << lent.status().message();
  EXPECT_EQ(lent->info.sequence, 0u);
  // Four buffers: one lent, three queued; a fifth exposure overwrites the
  // oldest queued pair (sequence 1), as a V4L2 queue would.
  ASSERT_TRUE(b.head.camera_trigger().Pulse(b.clock, 10).ok());
  EXPECT_EQ(b.head.dropped_frames(), 1u);
  EXPECT_EQ(cam.counters().dropped, 1u);
  auto next = cam.Acquire(b.clock.DeadlineIn(0));
  ASSERT_TRUE(next.ok());
  EXPECT_EQ(next->info.sequence, 2u);
  EXPECT_NE(next->left.data, lent->left.data) << "a lent buffer is never reused";
  ASSERT_TRUE(cam.Release(*lent).ok());
  EXPECT_FALSE(cam.Release(*lent).ok()) << "released twice";
  ASSERT_TRUE(cam.Release(*next).ok());
  EXPECT_EQ(cam.Flush(), 2) << "sequences 3 and 4 were still queued";
  EXPECT_EQ(cam.Acquire(b.clock.DeadlineIn(0)).status().code(), Code::kDeadlineExceeded);
  // A stalled camera delivers nothing.
  b.head.SetStalled(true);
  ASSERT_TRUE(b.head.camera_trigger().Pulse(b.clock, 10).ok());
  EXPECT_EQ(cam.Acquire(b.clock.DeadlineIn(0)).status().code(), Code::kDeadlineExceeded);
  b.head.SetStalled(false);
  ASSERT_TRUE(b.head.camera_trigger().Pulse(b.clock, 10).ok());
  EXPECT_TRUE(cam.Acquire(b.clock.DeadlineIn(0)).ok());
}

TEST(SimHead, ShowsWhatTheProjectorSelected) {
  Bench b;
  b.Setup(test::QuarterRig(), test::ReferenceScene("plate"));
  ASSERT_TRUE(b.head.camera().Start().ok());
  auto grab = [&](hal::Illumination what, int index) {
    EXPECT_TRUE(b.head.projector().Select(what, index).ok());
    EXPECT_TRUE(b.head.camera_trigger().Pulse(b.clock, 10).ok());
    EXPECT_TRUE(Take(b.head.camera(), &b.l, &b.r).ok());
    return b.Mean(b.l);
  };
  const double dark = grab(hal::Illumination::kDark, 0);
  const double white = grab(hal::Illumination::kUniform, 0);
  const double half = grab(hal::Illumination::kPattern, 0);
  EXPECT_LT(dark, 20);    // ambient only
  EXPECT_GT(white, 120);  // lit plate
  EXPECT_GT(half, dark + 0.3 * (white - dark));
  EXPECT_LT(half, dark + 0.7 * (white - dark));
  EXPECT_EQ(b.head.projector().Select(hal::Illumination::kPattern, 5).code(), Code::kOutOfRange);
}

TEST(SimHead, NoiseMatchesTheModel) {
  Bench b;
  const sim::RigConfig rig = test::QuarterRig();
  b.Setup(rig, test::ReferenceScene("plate"));
  ASSERT_TRUE(b.head.camera().Start().ok());
  ASSERT_TRUE(b.head.projector().Select(hal::Illumination::kUniform).ok());
  Image<std::uint8_t> first;
  first.Allocate(b.l.width(), b.l.height());
  ASSERT_TRUE(b.head.camera_trigger().Pulse(b.clock, 10).ok());
  ASSERT_TRUE(Take(b.head.camera(), &first, &b.r).ok());
  ASSERT_TRUE(b.head.camera_trigger().Pulse(b.clock, 10).ok());
  ASSERT_TRUE(Take(b.head.camera(), &b.l, &b.r).ok());
  // Difference of two exposures of the same scene: var = 2 * (read^2 + signal / e).
  double s = 0, s2 = 0, sig = 0;
  int n = 0;
  for (int y = 20; y < b.l.height() - 20; ++y)
    for (int x = 80; x < b.l.width() - 20; ++x) {
      const double a = first.view().at(x, y), c = b.l.view().at(x, y);
      if (a > 245 || c > 245 || a < 10) continue;
      s += a - c;
      s2 += (a - c) * (a - c);
      sig += 0.5 * (a + c);
      ++n;
    }
  ASSERT_GT(n, 1000);
  const double var = s2 / n - (s / n) * (s / n);
  const double mean_signal = sig / n - rig.radiometry.dark_dn;
  const double expected = 2 * (rig.radiometry.read_noise_dn * rig.radiometry.read_noise_dn +
                               mean_signal / rig.radiometry.electrons_per_dn);
  // Blur is applied before noise, so the model holds per pixel; allow 20 %.
  EXPECT_NEAR(var, expected, 0.2 * expected);
}

TEST(SimHead, GroundTruthDepthAndShadows) {
  const sim::RigConfig rig = test::QuarterRig();
  sim::SimHead head;
  sim::Scene flat;
  sim::Primitive floor;
  floor.type = sim::Primitive::Type::kPlane;  // unbounded plane z = 0, 600 mm below the head
  ASSERT_TRUE(flat.Add(floor).ok());
  ASSERT_TRUE(head.Configure(rig, flat).ok());
  // Principal ray of the left camera: tilted by half the vergence.
  const double half = 0.5 * 8.0 * M_PI / 180.0;
  const Eigen::Vector3d ray = rig.left.Ray({rig.left.cx, rig.left.cy});
  const auto t = head.TraceLeftRay(ray);
  ASSERT_TRUE(t.hit);
  EXPECT_NEAR(t.point_left.z(), 600.0 / std::cos(half), 1e-6);
  EXPECT_TRUE(t.lit);
  EXPECT_TRUE(t.seen_by_right);
  const int cx = static_cast<int>(std::lround(rig.left.cx)), cy = static_cast<int>(std::lround(rig.left.cy));
  EXPECT_NEAR(head.depth(0).at(cx, cy), 600.0 / std::cos(half), 0.5);

  // The box casts a projector shadow on the table and hides parts from the right camera.
  sim::SimHead boxed;
  ASSERT_TRUE(boxed.Configure(rig, test::ReferenceScene("box")).ok());
  int hits = 0, shadow = 0, hidden = 0;
  for (int y = 0; y < rig.left.height; y += 2)
    for (int x = 0; x < rig.left.width; x += 2) {
      const auto tr = boxed.TraceLeftRay(rig.left.Ray({double(x), double(y)}));
      hits += tr.hit;
      shadow += tr.hit && !tr.lit;
      hidden += tr.hit && !tr.seen_by_right;
    }
  EXPECT_EQ(hits, (rig.left.width / 2) * (rig.left.height / 2));
  EXPECT_GT(shadow, 50);
  EXPECT_GT(hidden, 50);
}

}  // namespace
}  // namespace seamhead::test_hal_sim
