// The scan engine on the V4L2 backend against the real vivid driver, inside
// QEMU (scripts/vm/vmtest, "vivid n_devs=2 node_types=0x1,0x1"): cameras,
// calibration and scan settings from config/head-vivid.yaml (the path is the
// first argument), free-running cameras, null projector and trigger.
//
//  1. clean scans: every pair delivered in sequence; per-frame figures
//     (engine time between two Acquire calls, age of each frame when it is
//     delivered, frames exposed before their frame was selected);
//  2. how much slower than the frame period the engine may be before the
//     engine's consecutive-sequence check fails a scan (a delay added in
//     front of every Acquire; measured, printed);
//  3. the right stream stops mid-scan (vivid's "Percentage of Dropped
//     Buffers" = 100, set from the camera wrapper just before the engine asks
//     for frame 4): the scan faults with kDeadlineExceeded naming the frame,
//     within the dequeue timeout (capture.frame_timeout_ms); a scan while the
//     stream is still stopped faults at frame 0; once it is back a clean
//     scan follows (the stalled stream restarted) with no frame exposed
//     before the fault cleared, and a second clean scan after it.
// A clean scan that fails because the driver itself lost a frame (vivid's
// thread running late under emulation on a loaded host: "sequence jumped")
// is reported and repeated, once per phase; no other error is.
//
// Plain program (no framework): one line per check and
// "vm_engine_test: N passed, M failed"; exit 0 only if none failed.
#include <fcntl.h>
#include <linux/videodev2.h>
#include <strings.h>
#include <sys/ioctl.h>
#include <unistd.h>

#include <algorithm>
#include <cstdarg>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include "algo/stereo_rectify.h"
#include "firmware/config/config_files.h"
#include "firmware/engine/scan_engine.h"
#include "firmware/engine/thread_pool.h"
#include "firmware/head/head_config.h"
#include "hal/clock.h"
#include "tests/hal/linux/vm_check.h"
#include "hal/linux/v4l2_camera.h"
#include "hal/null/null_devices.h"

namespace seamhead {
namespace {

using vm::Check;
using vm::failed;
using vm::passed;

using vm::SetControl;

using vm::Ms;

// The V4L2 camera as the engine sees it, with a log of every Acquire, an
// optional delay in front of each (a slower engine) and a stream stop
// injected just before the n-th Acquire of a scan.
class WatchedCamera final : public hal::StereoCamera {
 public:
  struct Call {
    bool ok = false;
    Code code = Code::kOk;
    std::uint32_t sequence = 0;
    hal::TimeNs timestamp = 0;
    hal::TimeNs entered = 0;  // the engine called Acquire (its deadline counts from here)
    hal::TimeNs called = 0;   // after the delay and the injected stop: the V4L2 camera is asked
    hal::TimeNs returned = 0;
  };
  WatchedCamera(linux_hal::V4l2StereoCamera& cam, hal::Clock& clock) : cam_(cam), clock_(clock) {
    calls_.reserve(4096);
  }
  // A new scan: log from here; stop the right stream before Acquire `stop_at` (-1: never).
  void BeginScan(int stop_at = -1, int delay_ms = 0) {
    first_ = calls_.size();
    stop_at_ = stop_at;
    delay_ms_ = delay_ms;
    stopped_at_ = 0;
  }
  const Call* begin() const { return calls_.data() + first_; }
  const Call* end() const { return calls_.data() + calls_.size(); }
  int count() const { return static_cast<int>(calls_.size() - first_); }
  const Call& at(int i) const { return calls_[first_ + i]; }
  // Every call since the start, whatever the scan.
  int total() const { return static_cast<int>(calls_.size()); }
  const Call& absolute(int i) const { return calls_[i]; }
  hal::TimeNs stopped_at() const { return stopped_at_; }

 private:
  int DoWidth() const override { return cam_.width(); }
  int DoHeight() const override { return cam_.height(); }
  Status DoStart() override { return cam_.Start(); }
  Status DoStop() override { return cam_.Stop(); }
  bool DoStarted() const override { return cam_.started(); }
  Result<hal::StereoFrame> DoAcquire(hal::TimeNs deadline) override {
    const hal::TimeNs entered = clock_.Now();
    if (delay_ms_ > 0) clock_.SleepFor(static_cast<hal::TimeNs>(delay_ms_) * hal::kNsPerMs);
    if (count() == stop_at_) {
      if (!SetControl(cam_.device_path(1), "Percentage of Dropped Buffers", 100))
        std::printf("  (could not set the drop control on %s)\n", cam_.device_path(1));
      stopped_at_ = clock_.Now();
    }
    Call c;
    c.entered = entered;
    c.called = clock_.Now();
    // The engine's deadline was computed before our delay: keep its length.
    Result<hal::StereoFrame> r = cam_.Acquire(deadline + static_cast<hal::TimeNs>(delay_ms_) * hal::kNsPerMs);
    c.returned = clock_.Now();
    c.ok = r.ok();
    c.code = r.ok() ? Code::kOk : r.status().code();
    if (r.ok()) {
      c.sequence = r->info.sequence;
      c.timestamp = r->info.timestamp_ns;
    }
    calls_.push_back(c);
    return r;
  }
  Status DoRelease(const hal::StereoFrame& frame) override { return cam_.Release(frame); }
  int DoFlush() override { return cam_.Flush(); }
  hal::CameraCounters DoCounters() const override { return cam_.counters(); }

  linux_hal::V4l2StereoCamera& cam_;
  hal::Clock& clock_;
  std::vector<Call> calls_;
  std::size_t first_ = 0;
  int stop_at_ = -1, delay_ms_ = 0;
  hal::TimeNs stopped_at_ = 0;
};

struct Figures {
  double max_engine_ms = 0;                    // between a pair's return and the next Acquire call
  double min_age_ms = 1e9, max_age_ms = -1e9;  // return time - frame timestamp (signed)
  int before_select = 0;                       // frames stamped before the engine selected their frame
};

// Frame k (k >= 1) is selected right after pair k-1 is returned (the engine
// exposes the next frame before it rectifies).
Figures Measure(const WatchedCamera& cam) {
  Figures f;
  for (int i = 0; i < cam.count(); ++i) {
    const WatchedCamera::Call& c = cam.at(i);
    if (!c.ok) continue;
    const double age = Ms(c.returned) - Ms(c.timestamp);
    f.min_age_ms = std::min(f.min_age_ms, age);
    f.max_age_ms = std::max(f.max_age_ms, age);
    if (i > 0 && cam.at(i - 1).ok) {
      f.max_engine_ms = std::max(f.max_engine_ms, Ms(c.entered - cam.at(i - 1).returned));
      f.before_select += c.timestamp < cam.at(i - 1).returned;
    }
  }
  return f;
}

// One scan with its figures and what the camera counted meanwhile.
struct Outcome {
  Status status;
  fw::ScanReport report;
  Figures figures;
  hal::CameraCounters delta;
  bool in_sequence = true;  // every pair delivered came after the one before (free-running: gaps allowed)
};

Outcome ScanOnce(fw::ScanEngine& engine, WatchedCamera& cam, int stop_at = -1, int delay_ms = 0) {
  Outcome o;
  const hal::CameraCounters before = cam.counters();
  cam.BeginScan(stop_at, delay_ms);
  o.status = engine.Scan(&o.report);
  o.figures = Measure(cam);
  const hal::CameraCounters after = cam.counters();
  o.delta.frames = after.frames - before.frames;
  o.delta.dropped = after.dropped - before.dropped;
  o.delta.timeouts = after.timeouts - before.timeouts;
  o.delta.out_of_order = after.out_of_order - before.out_of_order;
  o.delta.restarts = after.restarts - before.restarts;
  for (int i = 1; i < cam.count(); ++i)
    o.in_sequence &= cam.at(i).ok && cam.at(i).sequence > cam.at(i - 1).sequence;
  return o;
}

// A clean scan; once per phase, a scan the driver lost a frame in (vivid's
// thread ran late under emulation: "sequence jumped") is reported and
// repeated. Never for any other error. `retries` counts what was used.
Outcome CleanScan(fw::ScanEngine& engine, WatchedCamera& cam, int* retries) {
  Outcome o = ScanOnce(engine, cam);
  if (!o.status.ok() && o.status.code() == Code::kDataLoss &&
      std::strstr(o.status.message(), "sequence jumped") && *retries < 1) {
    ++*retries;
    std::printf("  (retry: %s; dropped +%u - frames lost in the driver under emulation)\n",
                o.status.message(), o.delta.dropped);
    o = ScanOnce(engine, cam);
  }
  return o;
}

void PrintCounters(const hal::StereoCamera& cam) {
  const hal::CameraCounters c = cam.counters();
  std::printf("  counters: frames %u dropped %u timeouts %u out_of_order %u restarts %u reopens %u\n",
              c.frames, c.dropped, c.timeouts, c.out_of_order, c.restarts, c.reopens);
}

int Run(const char* config_path) {
  Result<fw::HeadConfig> config = fw::LoadHeadConfig(config_path);
  if (!Check(config.ok(), "read %s: %s", config_path, config.ok() ? "ok" : config.status().message()))
    return 1;
  if (!Check(config->backend == fw::HeadConfig::Backend::kV4l2 && !config->linux_devices.trigger &&
                 !config->linux_devices.projector,
             "backend v4l2, free-running cameras, no projector"))
    return 1;
  Result<StereoCalibration> calib = fw::LoadCalibration(config->calibration);
  if (!Check(calib.ok(), "calibration %s: %s", config->calibration.c_str(),
             calib.ok() ? "ok" : calib.status().message()))
    return 1;
  const fw::ScanConfig& scan = config->scan;
  const linux_hal::V4l2CameraConfig& cc = config->linux_devices.camera;
  const double period_ms = cc.interval_den ? 1000.0 * cc.interval_num / cc.interval_den : 0;
  std::printf("  %dx%d at %d/%d s (%.1f ms), %d buffers, pair tolerance %d us, frame timeout %d ms\n",
              cc.width, cc.height, cc.interval_num, cc.interval_den, period_ms, cc.buffers,
              cc.pair_tolerance_us, scan.frame_timeout_ms);

  hal::SteadyClock clock;
  linux_hal::V4l2StereoCamera v4l2(cc, clock);
  WatchedCamera cam(v4l2, clock);
  hal::NullProjector projector;
  hal::NullDigitalOut trigger;
  fw::ThreadPool pool(config->threads);
  Result<Rectification> rect = ComputeRectification(*calib, scan.rectify_alpha);
  if (!Check(rect.ok(), "rectification: %s", rect.ok() ? "ok" : rect.status().message())) return 1;
  const fw::FramePlan plan =
      fw::MakeFramePlan(PatternFrameCount(scan.patterns), scan.capture_uniform, scan.capture_dark);
  hal::Devices devices;
  devices.camera = &cam;
  devices.projector = &projector;
  devices.camera_trigger = &trigger;
  devices.clock = &clock;
  devices.free_running = true;  // vivid has no trigger input: frames come at 30 fps
  fw::ScanEngine engine;
  Status st = engine.Configure(*calib, *rect, scan, plan, devices, &pool);
  if (!Check(st.ok(), "configure: %s", st.message())) return 1;
  st = engine.Start();
  if (!Check(st.ok(), "start (both vivid streams): %s", st.message())) return 1;
  std::printf("  left %s, right %s, %d frames per scan\n", v4l2.device_path(0), v4l2.device_path(1),
              plan.count);

  // 1. Clean scans.
  Figures all;
  int clean = 0, retries = 0;
  for (int s = 0; s < 5; ++s) {
    const Outcome o = CleanScan(engine, cam, &retries);
    clean += o.status.ok() && o.in_sequence && cam.count() == plan.count;
    all.max_engine_ms = std::max(all.max_engine_ms, o.figures.max_engine_ms);
    all.min_age_ms = std::min(all.min_age_ms, o.figures.min_age_ms);
    all.max_age_ms = std::max(all.max_age_ms, o.figures.max_age_ms);
    all.before_select += o.figures.before_select;
    std::printf(
        "  scan %u: %s; first sequence %u, stale %d, skipped %d, capture %.0f ms, rectify %.1f ms, match %.0f ms, "
        "%d valid points; engine <= %.1f ms/frame, frame age %.1f..%.1f ms; dropped +%u, out_of_order +%u\n",
        o.report.scan_id, o.status.ok() ? "ok" : o.status.message(), o.report.first_sequence,
        o.report.stale_frames, o.report.skipped_frames, o.report.ms.capture, o.report.ms.rectify, o.report.ms.match,
        o.report.valid_points, o.figures.max_engine_ms, o.figures.min_age_ms, o.figures.max_age_ms,
        o.delta.dropped, o.delta.out_of_order);
  }
  Check(clean == 5, "5 clean scans, every pair after the one before (%d)", clean);
  std::printf(
      "  measured: engine %.1f ms per frame at most (frame period %.1f ms), frames returned %.1f..%.1f ms "
      "after their timestamp, %d of %d stamped before their frame was selected\n",
      all.max_engine_ms, period_ms, all.min_age_ms, all.max_age_ms, all.before_select, 5 * (plan.count - 1));
  PrintCounters(cam);

  // 2. A slower engine: how far behind the free-running cameras can it fall?
  const int delays[] = {10, 25, 40, 50, 70};
  for (const int d : delays) {
    int ok = 0;
    std::string first_error;
    Figures f;
    hal::CameraCounters sum;
    for (int s = 0; s < 3; ++s) {
      const Outcome o = ScanOnce(engine, cam, -1, d);
      f.max_age_ms = std::max(f.max_age_ms, o.figures.max_age_ms);
      f.before_select += o.figures.before_select;
      sum.dropped += o.delta.dropped;
      sum.out_of_order += o.delta.out_of_order;
      ok += o.status.ok();
      if (!o.status.ok() && first_error.empty()) first_error = o.status.message();
    }
    std::printf(
        "  measured: +%d ms per frame (%.2f x the frame period): %d of 3 scans ok, frame age <= %.0f ms, "
        "%d stamped before selection, dropped +%u, out_of_order +%u%s%s\n",
        d, period_ms > 0 ? d / period_ms : 0.0, ok, f.max_age_ms, f.before_select, sum.dropped,
        sum.out_of_order, first_error.empty() ? "" : "; first failure: ", first_error.c_str());
  }
  (void)ScanOnce(engine, cam);  // back to full speed
  PrintCounters(cam);
  const hal::CameraCounters before_fault = cam.counters();

  // 3. The right stream stops just before frame 4 is asked for.
  st = ScanOnce(engine, cam, 4).status;
  int failed_at = -1;
  for (int i = 0; i < cam.count(); ++i)
    if (!cam.at(i).ok) {
      failed_at = i;
      break;
    }
  const double waited = failed_at >= 0 ? Ms(cam.at(failed_at).returned - cam.at(failed_at).entered) : 0;
  const double since_stop = failed_at >= 0 ? Ms(cam.at(failed_at).returned - cam.stopped_at()) : 0;
  char frame_tag[32];
  std::snprintf(frame_tag, sizeof(frame_tag), "frame %d (", failed_at);
  Check(!st.ok() && st.code() == Code::kDeadlineExceeded, "stream stopped mid-scan: %s: %s",
        CodeName(st.code()), st.message());
  Check(failed_at >= 4 && failed_at <= 5 && std::strstr(st.message(), frame_tag) != nullptr,
        "the fault names frame %d, the first pair asked for after the stop", failed_at);
  Check(waited >= scan.frame_timeout_ms - 1 && waited < scan.frame_timeout_ms + 150,
        "fault %.0f ms after the engine asked for the frame (%.0f ms after the stop; dequeue timeout %d ms)",
        waited, since_stop, scan.frame_timeout_ms);
  Check(engine.state() == fw::ScanEngine::State::kFault, "engine in Fault");
  hal::TimeNs aborted_end = cam.count() ? cam.at(cam.count() - 1).returned : clock.Now();

  // A scan while the stream is still stopped: faults at its first frame.
  st = ScanOnce(engine, cam).status;
  Check(!st.ok() && st.code() == Code::kDeadlineExceeded && std::strstr(st.message(), "frame 0 (") != nullptr,
        "scan while stopped: %s", st.message());
  aborted_end = cam.count() ? cam.at(cam.count() - 1).returned : clock.Now();

  // Back: the next scan restarts the stalled stream and is clean.
  Check(SetControl(v4l2.device_path(1), "Percentage of Dropped Buffers", 0), "right stream back (drop 0 %%)");
  const hal::TimeNs cleared = clock.Now();
  const int after_fault = cam.total();  // every pair delivered from here on (retries included)
  retries = 0;
  for (int s = 0; s < 2; ++s) {
    const Outcome o = CleanScan(engine, cam, &retries);
    const fw::ScanReport& r = o.report;
    st = o.status;
    Check(
        st.ok() && cam.count() == plan.count && o.in_sequence,
        "scan %u after the fault: %s, %d pairs in sequence from %u, %d stale pairs dropped, %d valid points",
        r.scan_id, st.ok() ? "ok" : st.message(), cam.count(), r.first_sequence, r.stale_frames,
        r.valid_points);
  }
  // No pair of the aborted scans was delivered after them: every timestamp is later.
  hal::TimeNs oldest = ~hal::TimeNs{0};
  int delivered = 0;
  for (int i = after_fault; i < cam.total(); ++i)
    if (cam.absolute(i).ok) {
      oldest = std::min(oldest, cam.absolute(i).timestamp);
      ++delivered;
    }
  Check(
      delivered > 0 && oldest > aborted_end && oldest > cleared,
      "%d pairs after the fault, the oldest stamped %.1f ms after the aborted scan ended, %.1f ms after the "
      "stream came back",
      delivered, Ms(oldest - std::min(oldest, aborted_end)), Ms(oldest - std::min(oldest, cleared)));
  const hal::CameraCounters c = cam.counters();
  Check(c.timeouts == before_fault.timeouts + 2 && c.restarts >= before_fault.restarts + 1,
        "2 more timeouts (%u), the stalled stream restarted (%u restarts)",
        c.timeouts - before_fault.timeouts, c.restarts - before_fault.restarts);
  PrintCounters(cam);
  Check(engine.Stop().ok(), "stop");

  std::printf("vm_engine_test: %d passed, %d failed\n", passed, failed);
  return failed == 0 ? 0 : 1;
}

}  // namespace
}  // namespace seamhead

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: vm_engine_test <head-vivid.yaml>\n");
    return 2;
  }
  return seamhead::Run(argv[1]);
}
