// The V4L2 backend against the real vivid driver, inside QEMU (run by
// scripts/vm/vmtest with "vivid n_devs=2 node_types=0x1,0x1": two capture
// devices /dev/video0, /dev/video1). Faults are made by vivid's own
// error-injection controls, set from a second file descriptor as a
// technician's tool would: "Percentage of Dropped Buffers" = 100 stops one
// stream's frames, "Inject Fatal Streaming Error" breaks a stream,
// "Inject VIDIOC_STREAMON Error" makes its restart fail.
// Plain program (no framework): prints one line per check and
// "vm_v4l2_test: N passed, M failed"; exit 0 only if none failed.
#include <fcntl.h>
#include <linux/videodev2.h>
#include <strings.h>
#include <sys/ioctl.h>
#include <unistd.h>

#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <cstdlib>
#include <vector>

#include "hal/clock.h"
#include "tests/hal/linux/vm_check.h"
#include "hal/linux/v4l2_camera.h"

namespace seamhead {
namespace {

using linux_hal::V4l2CameraConfig;
using linux_hal::V4l2Format;
using linux_hal::V4l2StereoCamera;

using vm::Check;
using vm::failed;
using vm::passed;

using vm::SetControl;

using vm::Ms;

V4l2CameraConfig VividConfig() {
  V4l2CameraConfig c;
  c.left.device = "/dev/video0";
  c.right.device = "platform:vivid-001";  // by stable id, as a real head would
  c.width = 320;
  c.height = 180;
  c.interval_num = 1;
  c.interval_den = 30;
  c.buffers = 4;
  c.pair_tolerance_us = 16000;  // free-running cameras: up to half a frame apart
  c.restart_after_timeouts = 2;
  c.reopen_after_restarts = 1;
  return c;
}

// Acquires `n` pairs; checks sequences and timestamps increase. Returns the last timestamp.
hal::TimeNs Stream(V4l2StereoCamera& cam, hal::Clock& clock, int n, const char* what,
                   hal::TimeNs not_before = 0) {
  std::uint32_t last_seq = 0;
  hal::TimeNs last_ts = 0, first_ts = 0;
  int got = 0, increasing = 0;
  for (int i = 0; i < n; ++i) {
    Result<hal::StereoFrame> f = cam.Acquire(clock.DeadlineIn(1000));
    if (!f.ok()) {
      Check(false, "%s: pair %d: %s", what, i, f.status().message());
      return last_ts;
    }
    if (i == 0) first_ts = f->info.timestamp_ns;
    if (i > 0 && f->info.sequence > last_seq && f->info.timestamp_ns > last_ts) ++increasing;
    last_seq = f->info.sequence;
    last_ts = f->info.timestamp_ns;
    ++got;
    if (!cam.Release(*f).ok()) Check(false, "%s: release %d", what, i);
  }
  Check(got == n && increasing == n - 1, "%s: %d pairs, sequence and timestamp increasing (%d of %d steps)",
        what, got, increasing, n - 1);
  if (not_before)
    Check(first_ts >= not_before, "%s: first pair exposed %.1f ms after the fault cleared (no stale frame)",
          what, Ms(first_ts) - Ms(not_before));
  return last_ts;
}

void PrintCounters(const V4l2StereoCamera& cam) {
  const hal::CameraCounters c = cam.counters();
  std::printf("  counters: frames %u dropped %u timeouts %u out_of_order %u restarts %u reopens %u\n",
              c.frames, c.dropped, c.timeouts, c.out_of_order, c.restarts, c.reopens);
}

int Run() {
  hal::SteadyClock clock;

  // --probe
  const std::vector<linux_hal::ProbedCamera> probed = linux_hal::ProbeCameras();
  linux_hal::PrintProbe(stdout, probed);
  int vivid = 0;
  for (const auto& p : probed) vivid += p.capture && p.driver == "vivid";
  Check(vivid == 2, "probe lists two vivid capture devices (%d)", vivid);

  // Format negotiation and streaming, GREY.
  V4l2StereoCamera cam(VividConfig(), clock);
  const Status started = cam.Start();
  if (!Check(started.ok(), "start GREY 320x180 @ 1/30 s: %s", started.message())) return 1;
  char f0[5], f1[5];
  Check(cam.pixel_format(0) == V4L2_PIX_FMT_GREY && cam.pixel_format(1) == V4L2_PIX_FMT_GREY,
        "negotiated %s / %s, right opened by bus_info as %s", linux_hal::FourccName(cam.pixel_format(0), f0),
        linux_hal::FourccName(cam.pixel_format(1), f1), cam.device_path(1));
  std::vector<std::uint8_t> grey(320 * 180);
  {
    Result<hal::StereoFrame> f = cam.Acquire(clock.DeadlineIn(2000));
    if (!Check(f.ok(), "first pair: %s", f.ok() ? "ok" : f.status().message())) return 1;
    int lo = 255, hi = 0;
    for (int y = 0; y < 180; ++y)
      for (int x = 0; x < 320; ++x) {
        const int v = f->left.at(x, y);
        grey[y * 320 + x] = static_cast<std::uint8_t>(v);
        lo = v < lo ? v : lo;
        hi = v > hi ? v : hi;
      }
    Check(hi - lo > 100, "left frame shows vivid's test pattern (gray %d..%d), stride %d", lo, hi,
          f->left.stride);
    (void)cam.Release(*f);
  }
  Stream(cam, clock, 20, "streaming");

  // Right stream stops: the deadline passes with a clear error, not a hang.
  Check(SetControl("/dev/video1", "Percentage of Dropped Buffers", 100), "vivid-001: drop 100 %% of frames");
  const hal::TimeNs fault_begin = clock.Now();
  for (int k = 0; k < 2; ++k) {
    const hal::TimeNs t0 = clock.Now();
    Result<hal::StereoFrame> f = cam.Acquire(clock.DeadlineIn(400));
    const double waited = Ms(clock.Now() - t0);
    Check(!f.ok() && f.status().code() == Code::kDeadlineExceeded && waited >= 399 && waited < 1000,
          "stopped stream: %s after %.0f ms (deadline 400 ms): %s",
          f.ok() ? "a frame" : CodeName(f.status().code()), waited, f.ok() ? "" : f.status().message());
  }
  // Back: the next Acquire restarts the stalled stream, and no frame from before is delivered.
  Check(SetControl("/dev/video1", "Percentage of Dropped Buffers", 0), "vivid-001: drop 0 %%");
  const hal::TimeNs fault_end = clock.Now();
  std::printf("  fault lasted %.0f ms\n", Ms(fault_end - fault_begin));
  Stream(cam, clock, 10, "recovered after restart", fault_end - 34 * hal::kNsPerMs);
  Check(cam.counters().timeouts == 2 && cam.counters().restarts == 1, "2 timeouts, 1 restart (%u, %u)",
        cam.counters().timeouts, cam.counters().restarts);

  // A broken stream (vb2 queue error): kUnavailable, then restart.
  Check(SetControl("/dev/video0", "Inject Fatal Streaming Error", 1), "vivid-000: fatal streaming error");
  Result<hal::StereoFrame> f = cam.Acquire(clock.DeadlineIn(1000));
  Check(!f.ok() && f.status().code() == Code::kUnavailable, "broken stream: %s",
        f.ok() ? "a frame?" : f.status().message());
  Stream(cam, clock, 5, "after restart of the broken stream", clock.Now() - 34 * hal::kNsPerMs);
  Check(cam.counters().restarts == 2, "2 restarts (%u)", cam.counters().restarts);

  // Broken again and the restart fails too: the device is reopened.
  Check(SetControl("/dev/video0", "Inject Fatal Streaming Error", 1) &&
            SetControl("/dev/video0", "Inject VIDIOC_STREAMON Error", 1),
        "vivid-000: fatal streaming error + STREAMON error");
  f = cam.Acquire(clock.DeadlineIn(1000));
  Check(!f.ok() && f.status().code() == Code::kUnavailable, "broken: %s",
        f.ok() ? "a frame?" : f.status().message());
  f = cam.Acquire(clock.DeadlineIn(1000));
  Check(!f.ok(), "restart fails: %s", f.ok() ? "a frame?" : f.status().message());
  Stream(cam, clock, 5, "after reopen", clock.Now() - 34 * hal::kNsPerMs);
  Check(cam.counters().reopens == 1, "1 reopen (%u)", cam.counters().reopens);

  // Flush drops what queued up while nobody acquired.
  clock.SleepFor(300 * hal::kNsPerMs);
  const hal::TimeNs flushed_at = clock.Now();
  const int flushed = cam.Flush();
  Check(flushed >= 2, "flush dropped %d queued pairs", flushed);
  Stream(cam, clock, 3, "after flush", flushed_at - 34 * hal::kNsPerMs);
  PrintCounters(cam);
  Check(cam.Stop().ok(), "stop");

  // YUYV: the luma taken out of the interleaved frame matches GREY's picture.
  V4l2CameraConfig yc = VividConfig();
  yc.format = V4l2Format::kYuyv;
  V4l2StereoCamera yuyv(yc, clock);
  const Status ys = yuyv.Start();
  if (Check(ys.ok() && yuyv.pixel_format(0) == V4L2_PIX_FMT_YUYV, "start YUYV: %s", ys.message())) {
    Stream(yuyv, clock, 5, "YUYV streaming");
    Result<hal::StereoFrame> y = yuyv.Acquire(clock.DeadlineIn(1000));
    if (Check(y.ok(), "YUYV pair: %s", y.ok() ? "ok" : y.status().message())) {
      // Same picture below vivid's text overlay: GREY is full range, YUYV's luma limited range
      // and vivid derives them with different matrices, so compare by correlation.
      double sg = 0, sy = 0, sgg = 0, syy = 0, sgy = 0, n = 0;
      for (int r = 90; r < 180; ++r)
        for (int x = 0; x < 320; ++x) {
          const double g = grey[r * 320 + x], v = y->left.at(x, r);
          sg += g, sy += v, sgg += g * g, syy += v * v, sgy += g * v, n += 1;
        }
      const double corr = (n * sgy - sg * sy) / std::sqrt((n * sgg - sg * sg) * (n * syy - sy * sy));
      // The two frames are taken some time apart and vivid's pattern moves: under a loaded
      // emulator 0.93 was seen; a wrong extraction (chroma, or every byte) scrambles the picture.
      Check(y->left.stride == 320 && corr > 0.8, "YUYV luma correlates %.4f with the GREY frame, stride %d",
            corr, y->left.stride);
      (void)yuyv.Release(*y);
    }
    (void)yuyv.Stop();
  }

  // A device that is not there: one clear line.
  V4l2CameraConfig bad = VividConfig();
  bad.right.device = "usb-0000:00:14.0-3";
  V4l2StereoCamera missing(bad, clock);
  const Status ms = missing.Start();
  Check(ms.code() == Code::kNotFound, "missing device: %s", ms.message());
  bad = VividConfig();
  bad.width = 333;
  V4l2StereoCamera odd(bad, clock);
  const Status os = odd.Start();
  Check(os.code() == Code::kInvalidArgument, "unsupported size: %s", os.message());

  std::printf("vm_v4l2_test: %d passed, %d failed\n", passed, failed);
  return failed == 0 ? 0 : 1;
}

}  // namespace
}  // namespace seamhead

int main() {
  return seamhead::Run();
}
