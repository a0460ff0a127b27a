// The scan engine against HAL mocks: the order of projector selections, the
// ready handshake and trigger pulses; borrowed frames given back; deadlines
// on a manual clock; faults named by frame.
#include <gtest/gtest.h>

#include <chrono>

#include "algo/stereo_rectify.h"
#include "firmware/engine/scan_engine.h"
#include "hal/mock/mock_clock.h"
#include "hal/mock/mock_head.h"
#include "hal/null/null_devices.h"
#include "test_util.h"

namespace seamhead::test_scan_engine {
namespace {

using test::Contains;
using Kind = mock::Event::Kind;

StereoCalibration SmallCalibration() {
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
  return c;
}

struct Fixture {
  mock::ManualClock clock;
  mock::EventLog log{&clock};
  mock::MockDigitalOut trigger{&log, 1};
  mock::MockProjector projector{clock, &log};
  mock::MockStereoCamera camera{320, 240, clock, &log};
  fw::ScanEngine engine;
  fw::FramePlan plan = fw::MakeFramePlan(8, true, true);
  fw::ScanConfig config;

  Fixture() {
    config.near_mm = 500;
    config.far_mm = 800;
    config.trigger_pulse_us = 250;
    projector.set_ready_delay_ns(2 * hal::kNsPerMs);
  }
  hal::Devices devices() {
    hal::Devices d;
    d.camera = &camera;
    d.projector = &projector;
    d.camera_trigger = &trigger;
    d.clock = &clock;
    return d;
  }
  Status Configure() {
    trigger.OnRising(mock::MockStereoCamera::Expose, &camera);
    const StereoCalibration c = SmallCalibration();
    auto rect = ComputeRectification(c, 0.0);
    if (!rect.ok()) return rect.status();
    SH_TRY(fw::UploadPatterns(config.patterns, projector));
    SH_TRY(engine.Configure(c, *rect, config, plan, devices()));
    return engine.Start();
  }
};

TEST(ScanEngine, SelectsWaitsReadyPulsesThenTakesEachFrameInOrder) {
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
  // The recorded order, frame by frame: select k, ready k, trigger high, low
  // (after the configured width), then frame k arrives; frame k is given back
  // after the next one has been exposed (rectification overlaps exposure).
  int i = 0;
  auto next = [&](Kind kind) {
    while (i < f.log.size() && f.log[i].kind != kind) ++i;
    return i < f.log.size() ? &f.log[i++] : nullptr;
  };
  for (int k = 0; k < f.plan.count; ++k) {
    const mock::Event* sel = next(Kind::kSelect);
    const mock::Event* ready = next(Kind::kReady);
    const mock::Event* high = next(Kind::kLineHigh);
    const mock::Event* low = next(Kind::kLineLow);
    const mock::Event* frame = next(Kind::kFrameAcquired);
    ASSERT_TRUE(sel && ready && high && low && frame) << "frame " << k << ": events missing or out of order";
    const int expect_sel = f.plan.frames[k].what == hal::Illumination::kPattern ? f.plan.frames[k].index
                           : f.plan.frames[k].what == hal::Illumination::kUniform ? -1
                                                                                   : -2;
    EXPECT_EQ(sel->value, expect_sel) << "frame " << k;
    EXPECT_EQ(ready->t - sel->t, 2 * hal::kNsPerMs) << "frame " << k << ": triggered before the pattern was ready";
    EXPECT_EQ(low->t - high->t, 250 * hal::kNsPerUs) << "frame " << k << ": pulse width";
    EXPECT_EQ(frame->value, static_cast<int>(100 + k)) << "frame " << k << ": sequence";
  }
  EXPECT_EQ(r.frames, 10);
  EXPECT_EQ(r.first_sequence, 100u);
  EXPECT_EQ(r.scan_id, 1u);
  // A second scan gets the next id; the cameras were started once, not per scan.
  ASSERT_TRUE(f.engine.Scan(&r).ok());
  EXPECT_EQ(r.scan_id, 2u);
  EXPECT_EQ(f.camera.starts(), 1);
}

TEST(ScanEngine, UploadsAndScansEveryPatternType) {
  for (PatternType type : {PatternType::kSawtooth, PatternType::kSinusoid, PatternType::kRandom}) {
    Fixture f;
    f.config.patterns.type = type;
    if (type == PatternType::kSinusoid) f.config.patterns.levels = 3;  // 3 periods x 4 shifts
    const int n = PatternFrameCount(f.config.patterns);
    f.plan = fw::MakeFramePlan(n, true, true);
    const Status s = f.Configure();
    ASSERT_TRUE(s.ok()) << PatternTypeName(type) << ": " << s.message();
    EXPECT_EQ(f.projector.loaded(), n) << PatternTypeName(type);
    fw::ScanReport r;
    const Status scan = f.engine.Scan(&r);
    ASSERT_TRUE(scan.ok()) << PatternTypeName(type) << ": " << scan.message();
    EXPECT_EQ(r.frames, n + 2) << PatternTypeName(type);
  }
}

TEST(ScanEngine, RefusesPatternsThatRepeatWithinTheWorkingRange) {
  Fixture f;
  f.config.patterns.levels = 2;
  f.config.patterns.coarsest_period_px = 16;  // repeats after 15 px of the mock's 64: 19 image px
  f.plan = fw::MakeFramePlan(4, true, true);
  const Status s = f.Configure();
  EXPECT_EQ(s.code(), Code::kOutOfRange);
  EXPECT_TRUE(Contains(s.message(), "working range [500, 800] mm needs")) << s.message();
  EXPECT_TRUE(Contains(s.message(), "change patterns.coarsest_period_px")) << s.message();
  EXPECT_EQ(f.engine.state(), fw::ScanEngine::State::kUnconfigured);
}

TEST(ScanEngine, EveryBorrowedFrameIsGivenBack) {
  Fixture f;
  ASSERT_TRUE(f.Configure().ok());
  fw::ScanReport r;
  ASSERT_TRUE(f.engine.Scan(&r).ok());
  EXPECT_EQ(f.camera.acquired(), f.plan.count);
  EXPECT_EQ(f.camera.lent(), 0);
  // Also when the scan faults half way (a garbage frame).
  f.camera.InjectBlackFrameAt(f.plan.count + 4);
  EXPECT_FALSE(f.engine.Scan(&r).ok());
  EXPECT_EQ(f.camera.lent(), 0) << "a frame of the failed scan was not given back";
  ASSERT_TRUE(f.engine.Scan(&r).ok());
  EXPECT_EQ(r.stale_frames, 0);
}

TEST(ScanEngine, APairLeftFromAnAbortedScanIsDroppedNotMixedIn) {
  Fixture f;
  ASSERT_TRUE(f.Configure().ok());
  // Frame 4's trigger line fails on its falling edge: the cameras exposed,
  // the scan aborts, the pair stays queued.
  f.trigger.InjectFailureAt(2 * 4 + 1);
  fw::ScanReport r;
  EXPECT_EQ(f.engine.Scan(&r).code(), Code::kUnavailable);
  EXPECT_EQ(f.camera.lent(), 0);
  // The next scan drops it and takes its frames from its own exposures only.
  ASSERT_TRUE(f.engine.Scan(&r).ok());
  EXPECT_EQ(r.stale_frames, 1);
  EXPECT_EQ(f.camera.flushed(), 1);
  EXPECT_EQ(r.first_sequence, 100u + 5) << "the first frame of the new scan is its own";
  EXPECT_EQ(f.camera.lent(), 0);
}

TEST(ScanEngine, AMissingFrameTimesOutOnTheClockWithoutSleeping) {
  Fixture f;
  f.config.frame_timeout_ms = 10 * 60 * 1000;  // ten minutes: a real sleep would hang the test
  ASSERT_TRUE(f.Configure().ok());
  f.camera.InjectTimeoutAt(3);
  fw::ScanReport r;
  const hal::TimeNs t0 = f.clock.Now();
  const auto wall0 = std::chrono::steady_clock::now();
  const Status s = f.engine.Scan(&r);
  const double wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
  EXPECT_EQ(s.code(), Code::kDeadlineExceeded);
  EXPECT_TRUE(Contains(s.message(), "frame 3 (pattern)")) << s.message();
  EXPECT_EQ(f.engine.state(), fw::ScanEngine::State::kFault);
  // The wait ended exactly at the deadline on the test clock.
  const hal::TimeNs waited = f.clock.Now() - t0;
  EXPECT_GE(waited, 600 * 1000 * hal::kNsPerMs);
  EXPECT_LT(waited, 601 * 1000 * hal::kNsPerMs);
  EXPECT_LT(wall_s, 60.0) << "the engine slept on the wall clock";
  EXPECT_EQ(f.camera.counters().timeouts, 1u);
}

TEST(ScanEngine, AProjectorThatNeverGetsReadyIsADeadlineNamingTheFrame) {
  Fixture f;
  ASSERT_TRUE(f.Configure().ok());
  f.projector.InjectNeverReadyAt(5);
  fw::ScanReport r;
  const Status s = f.engine.Scan(&r);
  EXPECT_EQ(s.code(), Code::kDeadlineExceeded);
  EXPECT_TRUE(Contains(s.message(), "frame 5 (pattern): projector:")) << s.message();
  EXPECT_EQ(f.camera.lent(), 0);
  EXPECT_EQ(f.trigger.rising_edges(), 5) << "the cameras must not be triggered for a pattern not on screen";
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

TEST(ScanEngine, FreeRunningCamerasMayHaveSequenceGapsTriggeredOnesMayNot) {
  Fixture f;
  f.trigger.OnRising(mock::MockStereoCamera::Expose, &f.camera);
  const StereoCalibration c = SmallCalibration();
  auto rect = ComputeRectification(c, 0.0);
  ASSERT_TRUE(rect.ok());
  hal::Devices d = f.devices();
  d.free_running = true;
  ASSERT_TRUE(f.engine.Configure(c, *rect, f.config, f.plan, d).ok());
  ASSERT_TRUE(f.engine.Start().ok());
  f.camera.InjectSequenceJumpAt(4);  // the camera ran on: three frames went by unused
  fw::ScanReport r;
  const Status s = f.engine.Scan(&r);
  ASSERT_TRUE(s.ok()) << s.message();
  EXPECT_EQ(r.skipped_frames, 3);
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

TEST(ScanEngine, ATriggerLineFailureNamesTheFrame) {
  Fixture f;
  ASSERT_TRUE(f.Configure().ok());
  f.trigger.InjectFailureAt(2 * 6);  // rising edge of frame 6
  fw::ScanReport r;
  const Status s = f.engine.Scan(&r);
  EXPECT_EQ(s.code(), Code::kUnavailable);
  EXPECT_TRUE(Contains(s.message(), "frame 6 (pattern): mock line 1")) << s.message();
}

TEST(ScanEngine, RefusesACameraOfTheWrongSize) {
  Fixture f;
  mock::MockStereoCamera small(160, 120, f.clock);
  hal::Devices d = f.devices();
  d.camera = &small;
  const Status s = f.engine.Configure(SmallCalibration(), Rectification{}, fw::ScanConfig{}, f.plan, d);
  EXPECT_EQ(s.code(), Code::kInvalidArgument);
  EXPECT_TRUE(Contains(s.message(), "camera delivers 160x120 but calibration is 320x240")) << s.message();
  fw::ScanReport r;
  EXPECT_EQ(f.engine.Scan(&r).code(), Code::kFailedPrecondition);
}

TEST(ScanEngine, OnTheNullBackendAScanFailsCleanly) {
  hal::NullCamera camera(320, 240);
  hal::NullProjector projector;
  hal::NullDigitalOut trigger;
  mock::ManualClock clock;
  hal::Devices d;
  d.camera = &camera;
  d.projector = &projector;
  d.camera_trigger = &trigger;
  d.clock = &clock;
  fw::ScanConfig config;
  const StereoCalibration c = SmallCalibration();
  auto rect = ComputeRectification(c, 0.0);
  ASSERT_TRUE(rect.ok());
  EXPECT_EQ(fw::UploadPatterns(config.patterns, projector).code(), Code::kResourceExhausted)
      << "a projector without pattern memory refuses the patterns";
  fw::ScanEngine engine;
  ASSERT_TRUE(engine.Configure(c, *rect, config, fw::MakeFramePlan(8, true, true), d).ok());
  ASSERT_TRUE(engine.Start().ok());
  fw::ScanReport r;
  const Status s = engine.Scan(&r);
  EXPECT_EQ(s.code(), Code::kUnavailable);
  EXPECT_TRUE(Contains(s.message(), "frame 0 (pattern): null camera")) << s.message();
}

}  // namespace
}  // namespace seamhead::test_scan_engine
