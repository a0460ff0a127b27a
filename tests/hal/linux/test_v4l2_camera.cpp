// The V4L2 stereo camera's state machine against a fake kernel: format
// negotiation, zero-copy lending, pairing, drop / out-of-order detection,
// timeouts that never hang, restart then reopen, counters.
#include <gtest/gtest.h>

#include <string>

#include "hal/linux/v4l2_camera.h"
#include "tests/hal/linux/fake_v4l2_kernel.h"
#include "tests/support/test_util.h"

namespace seamhead {
namespace {

using linux_hal::V4l2CameraConfig;
using linux_hal::V4l2Format;
using linux_hal::V4l2StereoCamera;
using testing::FakeV4l2Kernel;
using testing::ManualClock;

constexpr hal::TimeNs kPeriod = 33 * hal::kNsPerMs;

struct Rig {
  ManualClock clock;
  FakeV4l2Kernel kernel{clock};
  V4l2CameraConfig config;
  Rig() {
    kernel.Add("/dev/video0", "platform:fake-0");
    kernel.Add("/dev/video1", "platform:fake-1");
    config.left.device = "/dev/video0";
    config.right.device = "/dev/video1";
    config.width = 64;
    config.height = 32;
    config.buffers = 4;
    config.pair_tolerance_us = 1000;
  }
  // Both cameras stream `count` frames from `start`, the right 200 us later.
  void Stream(hal::TimeNs start, int count) {
    kernel.Stream(0, start, kPeriod, count);
    kernel.Stream(1, start + 200 * hal::kNsPerUs, kPeriod, count);
  }
};

using test::Contains;

TEST(V4l2Camera, NegotiatesGreyAndLendsTheDriversBuffersWithoutCopy) {
  Rig rig;
  rig.kernel.dev(0).pad = 16;  // bytesperline 80: the view keeps the driver's stride
  V4l2StereoCamera cam(rig.config, rig.clock, rig.kernel);
  ASSERT_TRUE(cam.Start().ok());
  EXPECT_EQ(cam.pixel_format(0), V4L2_PIX_FMT_GREY);
  rig.Stream(rig.clock.Now() + kPeriod, 1);
  Result<hal::StereoFrame> f = cam.Acquire(rig.clock.DeadlineIn(500));
  ASSERT_TRUE(f.ok()) << f.status().message();
  EXPECT_EQ(f->left.width, 64);
  EXPECT_EQ(f->left.stride, 80);
  EXPECT_EQ(f->right.stride, 64);
  // The view points into the fake driver's mmap buffer itself.
  bool in_driver_buffer = false;
  for (const auto& b : rig.kernel.dev(0).buffers) in_driver_buffer |= f->left.data == b.data();
  EXPECT_TRUE(in_driver_buffer);
  EXPECT_EQ(f->left.at(5, 3), FakeV4l2Kernel::Pixel(0, 5, 3));
  EXPECT_EQ(rig.kernel.held(0), 1);
  EXPECT_EQ(cam.lent(), 1);
  ASSERT_TRUE(cam.Release(*f).ok());
  EXPECT_EQ(rig.kernel.held(0), 0);
  EXPECT_EQ(cam.counters().frames, 1u);
  EXPECT_TRUE(cam.Stop().ok());
}

TEST(V4l2Camera, YuyvLumaIsDeinterleavedIntoContiguousRows) {
  Rig rig;
  rig.config.format = V4l2Format::kYuyv;
  V4l2StereoCamera cam(rig.config, rig.clock, rig.kernel);
  ASSERT_TRUE(cam.Start().ok());
  EXPECT_EQ(cam.pixel_format(1), V4L2_PIX_FMT_YUYV);
  rig.Stream(rig.clock.Now(), 2);
  Result<hal::StereoFrame> f = cam.Acquire(rig.clock.DeadlineIn(500));
  ASSERT_TRUE(f.ok()) << f.status().message();
  EXPECT_EQ(f->right.stride, 64);
  for (int y = 0; y < 32; ++y)
    for (int x = 0; x < 64; ++x) ASSERT_EQ(f->right.at(x, y), FakeV4l2Kernel::Pixel(0, x, y));
  ASSERT_TRUE(cam.Release(*f).ok());
}

TEST(V4l2Camera, AutoFallsBackToYuyvAndRefusesOtherFormatsWithOneLine) {
  Rig rig;
  rig.kernel.dev(0).formats = {V4L2_PIX_FMT_YUYV};
  {
    V4l2StereoCamera cam(rig.config, rig.clock, rig.kernel);
    ASSERT_TRUE(cam.Start().ok());
    EXPECT_EQ(cam.pixel_format(0), V4L2_PIX_FMT_YUYV);
    EXPECT_EQ(cam.pixel_format(1), V4L2_PIX_FMT_GREY);
  }
  rig.kernel.dev(1).formats = {V4L2_PIX_FMT_MJPEG};
  V4l2StereoCamera cam(rig.config, rig.clock, rig.kernel);
  const Status st = cam.Start();
  EXPECT_EQ(st.code(), Code::kInvalidArgument);
  EXPECT_TRUE(Contains(st, "right /dev/video1: does not offer GREY or YUYV (it offers: MJPG)"))
      << st.message();
  EXPECT_FALSE(cam.started());
  EXPECT_EQ(rig.kernel.dev(0).owner, -1);  // the left device was closed again
}

TEST(V4l2Camera, WrongSizeAndFrameIntervalAreRefusedAtStart) {
  Rig rig;
  rig.config.width = 640;
  V4l2StereoCamera cam(rig.config, rig.clock, rig.kernel);
  Status st = cam.Start();
  EXPECT_TRUE(Contains(st, "640x32 GREY not offered (driver chose 64x32 GREY)")) << st.message();

  Rig rig2;
  rig2.config.interval_num = 1;
  rig2.config.interval_den = 15;
  V4l2StereoCamera ok(rig2.config, rig2.clock, rig2.kernel);
  EXPECT_TRUE(ok.Start().ok());
  EXPECT_TRUE(ok.Stop().ok());
  rig2.config.interval_den = 60;
  V4l2StereoCamera bad(rig2.config, rig2.clock, rig2.kernel);
  st = bad.Start();
  EXPECT_TRUE(Contains(st, "frame interval 1/60 s not offered at 64x32 (driver chose 1/30 s)"))
      << st.message();
}

TEST(V4l2Camera, OpensByBusInfoAndReportsMissingDevices) {
  Rig rig;
  rig.config.right.device = "platform:fake-1";
  V4l2StereoCamera cam(rig.config, rig.clock, rig.kernel);
  ASSERT_TRUE(cam.Start().ok());
  EXPECT_STREQ(cam.device_path(1), "/dev/video1");
  ASSERT_TRUE(cam.Stop().ok());

  rig.config.right.device = "usb-0000:00:14.0-9";
  V4l2StereoCamera missing(rig.config, rig.clock, rig.kernel);
  Status st = missing.Start();
  EXPECT_EQ(st.code(), Code::kNotFound);
  EXPECT_TRUE(Contains(st, "right: no V4L2 capture device has bus_info or card 'usb-0000:00:14.0-9'"));

  rig.config.right.device = "/dev/video7";
  V4l2StereoCamera nopath(rig.config, rig.clock, rig.kernel);
  st = nopath.Start();
  EXPECT_EQ(st.code(), Code::kNotFound);
  EXPECT_TRUE(Contains(st, "camera: right /dev/video7: open failed: No such file or directory"))
      << st.message();
}

TEST(V4l2Camera, SetsTheTriggerModeControlOrSaysItIsMissing) {
  Rig rig;
  rig.kernel.dev(0).controls = {{"Brightness", 0}, {"Trigger Mode", 0}};
  rig.kernel.dev(1).controls = {{"Trigger Mode", 0}};
  rig.config.left.trigger_control = rig.config.right.trigger_control = "trigger mode";
  rig.config.left.trigger_value = rig.config.right.trigger_value = 2;
  {
    V4l2StereoCamera cam(rig.config, rig.clock, rig.kernel);
    ASSERT_TRUE(cam.Start().ok());
    EXPECT_EQ(rig.kernel.dev(0).controls[1].second, 2);
    EXPECT_EQ(rig.kernel.dev(1).controls[0].second, 2);
  }
  rig.kernel.dev(1).controls.clear();
  V4l2StereoCamera cam(rig.config, rig.clock, rig.kernel);
  const Status st = cam.Start();
  EXPECT_EQ(st.code(), Code::kNotFound);
  EXPECT_TRUE(Contains(st, "right /dev/video1: has no control 'trigger mode'")) << st.message();
}

TEST(V4l2Camera, PairsByTimestampAndDropsTheUnpairedFrame) {
  Rig rig;
  V4l2StereoCamera cam(rig.config, rig.clock, rig.kernel);
  ASSERT_TRUE(cam.Start().ok());
  const hal::TimeNs t0 = rig.clock.Now() + hal::kNsPerMs;
  rig.kernel.Stream(0, t0, kPeriod, 3);                              // left: 0, 33, 66 ms
  rig.kernel.Schedule(1, {t0 + 300 * hal::kNsPerUs});                // right: 0.3 ms
  rig.kernel.Schedule(1, {t0 + 2 * kPeriod + 300 * hal::kNsPerUs});  // right misses 33 ms
  Result<hal::StereoFrame> a = cam.Acquire(rig.clock.DeadlineIn(500));
  ASSERT_TRUE(a.ok()) << a.status().message();
  EXPECT_EQ(a->info.sequence, 0u);
  EXPECT_EQ(a->info.timestamp_ns, t0);
  ASSERT_TRUE(cam.Release(*a).ok());
  Result<hal::StereoFrame> b = cam.Acquire(rig.clock.DeadlineIn(500));
  ASSERT_TRUE(b.ok()) << b.status().message();
  EXPECT_EQ(b->info.sequence, 2u);  // left frame 1 had no partner
  EXPECT_EQ(b->info.timestamp_ns, t0 + 2 * kPeriod);
  EXPECT_EQ(cam.counters().out_of_order, 1u);
  EXPECT_EQ(cam.counters().frames, 2u);
  ASSERT_TRUE(cam.Release(*b).ok());
}

TEST(V4l2Camera, PairsBySequenceWhenToleranceIsZero) {
  Rig rig;
  rig.config.pair_tolerance_us = 0;
  V4l2StereoCamera cam(rig.config, rig.clock, rig.kernel);
  ASSERT_TRUE(cam.Start().ok());
  const hal::TimeNs t0 = rig.clock.Now();
  // Timestamps far apart (a camera stamping at its own readout), sequences in step; right starts at 10.
  for (int i = 0; i < 3; ++i) {
    rig.kernel.Schedule(0, {t0 + i * kPeriod, i});
    rig.kernel.Schedule(1, {t0 + i * kPeriod + 5 * hal::kNsPerMs, (i == 1 ? -1 : 10 + i)});
  }
  rig.kernel.dev(1).sequence = 10;
  for (std::uint32_t want : {0u, 1u, 2u}) {
    Result<hal::StereoFrame> f = cam.Acquire(rig.clock.DeadlineIn(500));
    ASSERT_TRUE(f.ok()) << f.status().message();
    EXPECT_EQ(f->info.sequence, want);
    ASSERT_TRUE(cam.Release(*f).ok());
  }
  EXPECT_EQ(cam.counters().out_of_order, 0u);
}

TEST(V4l2Camera, CountsDroppedAndOutOfOrderFrames) {
  Rig rig;
  V4l2StereoCamera cam(rig.config, rig.clock, rig.kernel);
  ASSERT_TRUE(cam.Start().ok());
  const hal::TimeNs t0 = rig.clock.Now();
  // Left: 0, 1, 5 (3 lost), 4 (backwards: never delivered), 6.
  const int left_seq[] = {0, 1, 5, 4, 6};
  const int right_at[] = {0, 1, 2, 4};  // frame slots the right camera delivers
  for (int i = 0; i < 5; ++i) rig.kernel.Schedule(0, {t0 + i * kPeriod, left_seq[i]});
  for (int i : right_at) rig.kernel.Schedule(1, {t0 + i * kPeriod, i});
  std::uint32_t got[4];
  for (int i = 0; i < 4; ++i) {
    Result<hal::StereoFrame> f = cam.Acquire(rig.clock.DeadlineIn(500));
    ASSERT_TRUE(f.ok()) << i << ": " << f.status().message();
    got[i] = f->info.sequence;
    ASSERT_TRUE(cam.Release(*f).ok());
  }
  EXPECT_EQ(got[0], 0u);
  EXPECT_EQ(got[1], 1u);
  EXPECT_EQ(got[2], 5u);
  EXPECT_EQ(got[3], 6u);
  EXPECT_EQ(cam.counters().dropped, 4u);       // left 2..4, right 3
  EXPECT_EQ(cam.counters().out_of_order, 1u);  // left 4 after 5
  EXPECT_EQ(cam.counters().frames, 4u);
}

TEST(V4l2Camera, TimesOutAtTheDeadlineNamingTheStalledDevice) {
  Rig rig;
  rig.config.restart_after_timeouts = 0;
  V4l2StereoCamera cam(rig.config, rig.clock, rig.kernel);
  ASSERT_TRUE(cam.Start().ok());
  rig.kernel.Stream(0, rig.clock.Now(), kPeriod, 100);  // the right camera sends nothing
  const hal::TimeNs deadline = rig.clock.DeadlineIn(250);
  Result<hal::StereoFrame> f = cam.Acquire(deadline);
  ASSERT_EQ(f.status().code(), Code::kDeadlineExceeded);
  EXPECT_EQ(rig.clock.Now(), deadline);  // waited exactly until the deadline, not longer
  EXPECT_TRUE(Contains(f.status(), "no stereo pair within 250 ms")) << f.status().message();
  EXPECT_TRUE(Contains(f.status(), "right /dev/video1: 0 frames - stalled")) << f.status().message();
  EXPECT_EQ(cam.counters().timeouts, 1u);
  EXPECT_EQ(rig.kernel.held(0), 0);  // nothing kept back
  // An already passed deadline returns at once.
  f = cam.Acquire(rig.clock.Now());
  EXPECT_EQ(f.status().code(), Code::kDeadlineExceeded);
  EXPECT_EQ(cam.counters().restarts, 0u);
}

TEST(V4l2Camera, NoFrameFromBeforeAFaultIsDeliveredAfterIt) {
  Rig rig;
  rig.config.restart_after_timeouts = 0;
  V4l2StereoCamera cam(rig.config, rig.clock, rig.kernel);
  ASSERT_TRUE(cam.Start().ok());
  const hal::TimeNs t0 = rig.clock.Now();
  rig.kernel.Stream(0, t0, kPeriod, 30);
  rig.kernel.Schedule(1, {t0 + 100 * hal::kNsPerUs});
  Result<hal::StereoFrame> f = cam.Acquire(rig.clock.DeadlineIn(100));
  ASSERT_TRUE(f.ok());
  ASSERT_TRUE(cam.Release(*f).ok());
  f = cam.Acquire(rig.clock.DeadlineIn(200));  // right stalls: the left frames pile up
  ASSERT_EQ(f.status().code(), Code::kDeadlineExceeded);
  const hal::TimeNs fault = rig.clock.Now();
  // The right camera is back; its frames pair with fresh left frames only.
  const hal::TimeNs back = t0 + 10 * kPeriod;
  for (int i = 0; i < 5; ++i) rig.kernel.Schedule(1, {back + i * kPeriod + 100 * hal::kNsPerUs});
  f = cam.Acquire(rig.clock.DeadlineIn(500));
  ASSERT_TRUE(f.ok()) << f.status().message();
  EXPECT_GE(f->info.timestamp_ns, fault);
  EXPECT_EQ(f->info.timestamp_ns, back);
  ASSERT_TRUE(cam.Release(*f).ok());
}

TEST(V4l2Camera, RestartsAStalledStreamAfterRepeatedTimeouts) {
  Rig rig;
  rig.config.restart_after_timeouts = 2;
  V4l2StereoCamera cam(rig.config, rig.clock, rig.kernel);
  ASSERT_TRUE(cam.Start().ok());
  const hal::TimeNs t0 = rig.clock.Now();
  rig.kernel.Stream(0, t0, kPeriod, 100);
  EXPECT_EQ(cam.Acquire(rig.clock.DeadlineIn(100)).status().code(), Code::kDeadlineExceeded);
  EXPECT_EQ(cam.Acquire(rig.clock.DeadlineIn(100)).status().code(), Code::kDeadlineExceeded);
  EXPECT_EQ(rig.kernel.dev(1).streamons, 1);  // the restart waits for the next Acquire
  rig.kernel.Stream(1, t0 + 8 * kPeriod + 200 * hal::kNsPerUs, kPeriod, 10);  // the right camera is back
  Result<hal::StereoFrame> f = cam.Acquire(rig.clock.DeadlineIn(500));
  EXPECT_EQ(rig.kernel.dev(1).streamoffs, 1);  // only the stalled device was restarted
  EXPECT_EQ(rig.kernel.dev(1).streamons, 2);
  EXPECT_EQ(rig.kernel.dev(0).streamons, 1);
  EXPECT_EQ(cam.counters().restarts, 1u);
  EXPECT_EQ(cam.counters().timeouts, 2u);
  ASSERT_TRUE(f.ok()) << f.status().message();
  ASSERT_TRUE(cam.Release(*f).ok());
}

TEST(V4l2Camera, RestartsAfterAFailureThenReopensAfterRepeatedFailures) {
  Rig rig;
  rig.config.reopen_after_restarts = 2;
  V4l2StereoCamera cam(rig.config, rig.clock, rig.kernel);
  ASSERT_TRUE(cam.Start().ok());
  rig.Stream(rig.clock.Now(), 200);
  rig.kernel.dev(1).dqbuf_fail = 3;  // fails on three Acquire calls in a row
  Result<hal::StereoFrame> f = cam.Acquire(rig.clock.DeadlineIn(100));
  EXPECT_EQ(f.status().code(), Code::kUnavailable);
  EXPECT_TRUE(Contains(f.status(), "camera: right /dev/video1: VIDIOC_DQBUF failed: Input/output error"))
      << f.status().message();
  f = cam.Acquire(rig.clock.DeadlineIn(100));  // restart 1, fails again
  EXPECT_EQ(f.status().code(), Code::kUnavailable);
  EXPECT_EQ(cam.counters().restarts, 1u);
  f = cam.Acquire(rig.clock.DeadlineIn(100));  // restart 2, fails again
  EXPECT_EQ(cam.counters().restarts, 2u);
  EXPECT_EQ(cam.counters().reopens, 0u);
  const int opens = rig.kernel.dev(1).opens;
  f = cam.Acquire(rig.clock.DeadlineIn(200));  // reopen, then frames again
  EXPECT_EQ(cam.counters().reopens, 1u);
  EXPECT_EQ(rig.kernel.dev(1).opens, opens + 1);
  ASSERT_TRUE(f.ok()) << f.status().message();
  ASSERT_TRUE(cam.Release(*f).ok());
  f = cam.Acquire(rig.clock.DeadlineIn(200));
  ASSERT_TRUE(f.ok()) << f.status().message();
  ASSERT_TRUE(cam.Release(*f).ok());
  EXPECT_EQ(cam.counters().restarts, 2u);
  EXPECT_EQ(cam.counters().frames, 2u);
}

TEST(V4l2Camera, AFailedReopenIsRetriedAndNamesTheDevice) {
  Rig rig;
  rig.config.reopen_after_restarts = 1;
  V4l2StereoCamera cam(rig.config, rig.clock, rig.kernel);
  ASSERT_TRUE(cam.Start().ok());
  rig.Stream(rig.clock.Now(), 200);
  rig.kernel.dev(0).broken = true;  // POLLERR / EIO until the stream is restarted
  rig.kernel.dev(0).streamon_fail = 1;
  EXPECT_EQ(cam.Acquire(rig.clock.DeadlineIn(100)).status().code(), Code::kUnavailable);
  Result<hal::StereoFrame> f = cam.Acquire(rig.clock.DeadlineIn(100));  // restart: STREAMON fails
  EXPECT_TRUE(Contains(f.status(), "VIDIOC_STREAMON failed")) << f.status().message();
  rig.kernel.dev(0).open_fail = 1;
  f = cam.Acquire(rig.clock.DeadlineIn(100));  // reopen: open fails
  EXPECT_TRUE(Contains(f.status(), "reopen: camera: left /dev/video0: open failed")) << f.status().message();
  f = cam.Acquire(rig.clock.DeadlineIn(100));  // reopen again: works
  ASSERT_TRUE(f.ok()) << f.status().message();
  EXPECT_EQ(cam.counters().reopens, 2u);
  ASSERT_TRUE(cam.Release(*f).ok());
}

TEST(V4l2Camera, RefusesWhenEveryBufferIsLentAndFlushDropsQueuedPairs) {
  Rig rig;
  rig.config.buffers = 3;
  V4l2StereoCamera cam(rig.config, rig.clock, rig.kernel);
  ASSERT_TRUE(cam.Start().ok());
  rig.Stream(rig.clock.Now(), 10);
  hal::StereoFrame lent[3];
  for (auto& l : lent) {
    Result<hal::StereoFrame> f = cam.Acquire(rig.clock.DeadlineIn(200));
    ASSERT_TRUE(f.ok()) << f.status().message();
    l = *f;
  }
  EXPECT_EQ(lent[0].left.data == lent[1].left.data, false);
  Result<hal::StereoFrame> f = cam.Acquire(rig.clock.DeadlineIn(200));
  EXPECT_EQ(f.status().code(), Code::kFailedPrecondition);
  for (auto& l : lent) ASSERT_TRUE(cam.Release(l).ok());
  EXPECT_EQ(cam.Release(lent[0]).code(), Code::kInvalidArgument);  // twice
  rig.clock.Advance(4 * kPeriod);
  rig.kernel.Deliver();
  EXPECT_EQ(cam.Flush(), 3);
  EXPECT_EQ(rig.kernel.held(0), 0);
  EXPECT_EQ(rig.kernel.held(1), 0);
  EXPECT_EQ(cam.Flush(), 0);
}

TEST(V4l2Camera, DamagedFrameIsDataLoss) {
  Rig rig;
  V4l2StereoCamera cam(rig.config, rig.clock, rig.kernel);
  ASSERT_TRUE(cam.Start().ok());
  rig.kernel.Schedule(0, {rig.clock.Now(), -1, V4L2_BUF_FLAG_ERROR});
  rig.kernel.Schedule(1, {rig.clock.Now()});
  Result<hal::StereoFrame> f = cam.Acquire(rig.clock.DeadlineIn(100));
  EXPECT_EQ(f.status().code(), Code::kDataLoss);
  EXPECT_TRUE(Contains(f.status(), "left /dev/video0: frame 0 damaged")) << f.status().message();
  EXPECT_EQ(rig.kernel.held(0), 0);
  EXPECT_EQ(rig.kernel.held(1), 0);
}

TEST(V4l2Camera, ConfigIsCheckedBeforeAnyDeviceIsOpened) {
  Rig rig;
  rig.config.buffers = 1;
  V4l2StereoCamera cam(rig.config, rig.clock, rig.kernel);
  EXPECT_EQ(cam.Start().code(), Code::kOutOfRange);
  EXPECT_EQ(rig.kernel.dev(0).opens, 0);
  rig.config.buffers = 4;
  rig.config.right.device = rig.config.left.device;
  EXPECT_EQ(linux_hal::ValidateV4l2Config(rig.config).code(), Code::kInvalidArgument);
  hal::StereoFrame none;
  V4l2StereoCamera idle(rig.config, rig.clock, rig.kernel);
  EXPECT_EQ(idle.Acquire(rig.clock.DeadlineIn(10)).status().code(), Code::kFailedPrecondition);
  EXPECT_EQ(idle.Release(none).code(), Code::kInvalidArgument);
}

TEST(V4l2Camera, ProbeListsDevicesAndFormats) {
  Rig rig;
  rig.kernel.dev(1).formats = {V4L2_PIX_FMT_YUYV};
  const std::vector<linux_hal::ProbedCamera> cams = linux_hal::ProbeCameras(rig.kernel);
  ASSERT_EQ(cams.size(), 2u);
  EXPECT_EQ(cams[1].path, "/dev/video1");
  EXPECT_EQ(cams[1].bus_info, "platform:fake-1");
  EXPECT_TRUE(cams[0].capture);
  ASSERT_EQ(cams[0].formats.size(), 2u);
  EXPECT_EQ(cams[0].formats[0], "GREY (fake format): 64x32");
  EXPECT_EQ(cams[1].formats[0], "YUYV (fake format): 64x32");
}

}  // namespace
}  // namespace seamhead
