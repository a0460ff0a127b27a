// The scan state machine against HAL mocks: the order of projector
// selections and trigger pulses, and faults named by frame.
#include <gtest/gtest.h>

#include "firmware/config_files.h"
#include "firmware/rectification.h"
#include "firmware/scan_engine.h"
#include "hal/mock/mock_head.h"
#include "test_util.h"

namespace seamhead {
namespace {

using test::Contains;

struct Fixture {
  mock::MockDigitalOut trigger;
  mock::MockProjector projector;
  mock::MockStereoCamera camera{320, 240};
  fw::ScanEngine engine;
  fw::FramePlan plan = fw::MakeFramePlan(8, true, true);

  Status Configure() {
    trigger.OnRising(mock::MockStereoCamera::Expose, &camera);
    StereoCalibration c;
    c.width = 320;
    c.height = 240;
    for (CameraModel* m : {&c.left, &c.right}) {
      m->fx = m->fy = 400;
      m->cx = 160;
      m->cy = 120;
      m->width = 320;
      m->height = 240;
    }
    c.T = Eigen::Vector3d(-150, 0, 0);
    auto rect = fw::ComputeRectification(c, 0.0);
    if (!rect.ok()) return rect.status();
    fw::ScanConfig config;
    config.near_mm = 500;
    config.far_mm = 800;
    return engine.Configure(c, *rect, config, plan, camera, projector, trigger);
  }
};

TEST(ScanEngine, SelectsThenTriggersEveryFrameOfThePlan) {
  Fixture f;
  ASSERT_TRUE(f.Configure().ok());
  EXPECT_EQ(f.projector.loaded(), 8);
  fw::ScanReport r;
  const Status s = f.engine.Scan(&r);
  ASSERT_TRUE(s.ok()) << s.message();
  EXPECT_EQ(f.engine.state(), fw::ScanEngine::State::kIdle);
  EXPECT_EQ(f.trigger.rising_edges(), f.plan.count);
  EXPECT_FALSE(f.trigger.state()) << "the trigger line is left inactive";
  ASSERT_EQ(f.projector.selections(), f.plan.count);
  for (int i = 0; i < f.plan.count; ++i) {
    EXPECT_EQ(f.projector.selection(i).what, f.plan.frames[i].what) << "frame " << i;
    EXPECT_EQ(f.projector.selection(i).index, f.plan.frames[i].index) << "frame " << i;
  }
  EXPECT_EQ(r.frames, 10);
  EXPECT_EQ(r.first_sequence, 100u);
  EXPECT_EQ(r.scan_id, 1u);
  // A second scan gets the next id.
  ASSERT_TRUE(f.engine.Scan(&r).ok());
  EXPECT_EQ(r.scan_id, 2u);
}

TEST(ScanEngine, AMissingFrameFaultsAndNamesIt) {
  Fixture f;
  ASSERT_TRUE(f.Configure().ok());
  f.camera.InjectTimeoutAt(3);
  fw::ScanReport r;
  const Status s = f.engine.Scan(&r);
  EXPECT_EQ(s.code(), Code::kDeadlineExceeded);
  EXPECT_TRUE(Contains(s.message(), "frame 3 (pattern)")) << s.message();
  EXPECT_EQ(f.engine.state(), fw::ScanEngine::State::kFault);
}

TEST(ScanEngine, LostFramesAreDataLoss) {
  Fixture f;
  ASSERT_TRUE(f.Configure().ok());
  f.camera.InjectSequenceJumpAt(4);
  fw::ScanReport r;
  const Status s = f.engine.Scan(&r);
  EXPECT_EQ(s.code(), Code::kDataLoss);
  EXPECT_TRUE(Contains(s.message(), "frame 4: sequence jumped from 103 to 107")) << s.message();
  EXPECT_EQ(f.engine.state(), fw::ScanEngine::State::kFault);
}

TEST(ScanEngine, AGarbageFrameIsDataLossNamingFrameAndCamera) {
  Fixture f;
  ASSERT_TRUE(f.Configure().ok());
  f.camera.InjectBlackFrameAt(8);  // the uniform frame
  fw::ScanReport r;
  const Status s = f.engine.Scan(&r);
  EXPECT_EQ(s.code(), Code::kDataLoss);
  EXPECT_TRUE(Contains(s.message(), "frame 8 (uniform): left image is flat (every sampled pixel 0)"))
      << s.message();
  EXPECT_EQ(f.engine.state(), fw::ScanEngine::State::kFault);
}

TEST(ScanEngine, RefusesACameraOfTheWrongSize) {
  Fixture f;
  mock::MockStereoCamera small(160, 120);
  StereoCalibration c;
  c.width = 320;
  c.height = 240;
  const Status s =
      f.engine.Configure(c, Rectification{}, fw::ScanConfig{}, f.plan, small, f.projector, f.trigger);
  EXPECT_EQ(s.code(), Code::kInvalidArgument);
  EXPECT_TRUE(Contains(s.message(), "camera delivers 160x120 but calibration is 320x240")) << s.message();
  fw::ScanReport r;
  EXPECT_EQ(f.engine.Scan(&r).code(), Code::kFailedPrecondition);
}

}  // namespace
}  // namespace seamhead
