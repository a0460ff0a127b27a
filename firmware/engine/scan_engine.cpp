#include "firmware/engine/scan_engine.h"

#include <cstring>

namespace seamhead::fw {
namespace {

// A garbage frame: every pixel on a sparse grid has the same value (a black
// or white buffer, a stuck sensor). Lit frames of a real scene never are.
bool IsFlat(Gray8 img, int* value) {
  const std::uint8_t v = img.at(0, 0);
  for (int y = 0; y < img.height; y += 7)
    for (int x = 0; x < img.width; x += 7)
      if (img.row(y)[x] != v) return false;
  *value = v;
  return true;
}

void CopyImage(Gray8 src, MutableGray8 dst) {
  for (int y = 0; y < src.height; ++y) std::memcpy(dst.row(y), src.row(y), src.width);
}

}  // namespace

Status UploadPatterns(const PatternConfig& config, hal::Projector& projector) {
  SH_TRY(ValidatePatterns(config));
  const int n = PatternFrameCount(config);
  std::unique_ptr<Image<std::uint8_t>[]> images = std::make_unique<Image<std::uint8_t>[]>(n);
  Gray8 views[limits::kMaxPatternFrames];
  for (int i = 0; i < n; ++i) {
    images[i].Allocate(projector.width(), projector.height());
    SH_TRY(RenderPatternFrame(config, i, images[i].view()));
    views[i] = images[i].view();
  }
  return projector.LoadPatterns({views, static_cast<std::size_t>(n)});
}

Status ScanEngine::Configure(const StereoCalibration& calib, const Rectification& rect,
                             const ScanConfig& config, const FramePlan& plan, const hal::Devices& devices,
                             Executor* executor) {
  state_ = State::kUnconfigured;
  if (!devices.camera || !devices.projector || !devices.camera_trigger)
    return Status::Error(Code::kInvalidArgument, "scan engine: needs a camera, a projector and a trigger line");
  executor_ = executor ? executor : &serial_;
  devices_ = devices;
  if (!devices_.clock) devices_.clock = &steady_;
  const int w = calib.width, h = calib.height;
  hal::StereoCamera& camera = *devices.camera;
  if (camera.width() != w || camera.height() != h)
    return Status::Error(Code::kInvalidArgument, "camera delivers %dx%d but calibration is %dx%d",
                         camera.width(), camera.height(), w, h);
  if (plan.count < 1 || plan.count > limits::kMaxFramesPerScan)
    return Status::Error(Code::kOutOfRange, "frame plan has %d frames (1..%d)", plan.count,
                         limits::kMaxFramesPerScan);
  if (plan.patterns() < 2)
    return Status::Error(Code::kInvalidArgument, "frame plan has %d pattern frames, need 2 or more",
                         plan.patterns());
  if (config.trigger_pulse_us < 1 || config.trigger_pulse_us > hal::DigitalOut::kMaxPulseUs)
    return Status::Error(Code::kOutOfRange, "trigger pulse %u us outside 1..%u", config.trigger_pulse_us,
                         hal::DigitalOut::kMaxPulseUs);
  calib_ = calib;
  rect_geom_ = rect;
  config_ = config;
  plan_ = plan;

  raw_.reset();
  if (config.keep_raw_frames) {
    raw_ = std::make_unique<Image<std::uint8_t>[]>(2 * plan.count);
    for (int i = 0; i < 2 * plan.count; ++i) raw_[i].Allocate(w, h);
  }
  rect_ = std::make_unique<Image<std::uint8_t>[]>(2 * plan.count);
  for (int i = 0; i < 2 * plan.count; ++i) rect_[i].Allocate(w, h);
  // Rectification lookup tables.
  Image<float> mx, my;
  mx.Allocate(w, h);
  my.Allocate(w, h);
  for (int cam = 0; cam < 2; ++cam) {
    const CameraModel& m = cam == 0 ? calib.left : calib.right;
    const Eigen::Matrix3d& R = cam == 0 ? rect.R1 : rect.R2;
    const Eigen::Matrix3d P = (cam == 0 ? rect.P1 : rect.P2).leftCols<3>();
    ComputeRectifyMap(m, R, P, mx.view(), my.view());
    SH_TRY(remap_[cam].Build(mx.view(), my.view(), w, h));
  }
  Eigen::Matrix4d cam_from_rect = Eigen::Matrix4d::Identity();
  cam_from_rect.topLeftCorner<3, 3>() = rect.R1.transpose();
  mount_from_rect_ = calib.robot_from_cam * cam_from_rect;
  SH_TRY(pipeline_.Configure(rect, mount_from_rect_, w, h, plan.patterns(), config, executor_, devices_.clock,
                             devices.projector->width()));
  state_ = State::kIdle;
  return Status::Ok();
}

Status ScanEngine::Start() {
  if (state_ == State::kUnconfigured)
    return Status::Error(Code::kFailedPrecondition, "scan engine: start before configure");
  if (devices_.camera->started()) return Status::Ok();
  return devices_.camera->Start().WithContext("camera start: ");
}

Status ScanEngine::Stop() {
  if (!devices_.camera || !devices_.camera->started()) return Status::Ok();
  return devices_.camera->Stop();
}

Status ScanEngine::Expose(int i, hal::TimeNs deadline) {
  const FrameRole& role = plan_.frames[i];
  SH_TRY(devices_.projector->Select(role.what, role.index));
  SH_TRY(devices_.projector->WaitReady(deadline).WithContext("projector: "));
  return devices_.camera_trigger->Pulse(*devices_.clock, config_.trigger_pulse_us);
}

void ScanEngine::RectifyTask(void* self, int cam) {
  ScanEngine* e = static_cast<ScanEngine*>(self);
  const Gray8 src = cam == 0 ? e->rectifying_.left : e->rectifying_.right;
  e->rectify_status_[cam] = e->remap_[cam].Apply(src, e->rect_[2 * e->rectifying_index_ + cam].view());
}

Status ScanEngine::Capture(ScanReport* r) {
  hal::StereoCamera& camera = *devices_.camera;
  hal::Clock& clock = *devices_.clock;
  r->stale_frames = camera.Flush();
  const hal::TimeNs t_start = clock.Now();
  hal::TimeNs rectify_ns = 0;
  std::uint32_t last = 0;
  const char* role = hal::IlluminationName(plan_.frames[0].what);
  if (Status s = Expose(0, clock.DeadlineIn(config_.frame_timeout_ms)); !s.ok())
    return s.WithContext("frame 0 (%s): ", role);
  for (int i = 0; i < plan_.count; ++i) {
    role = hal::IlluminationName(plan_.frames[i].what);
    if (cancel_ && cancel_->load(std::memory_order_relaxed))
      return Status::Error(Code::kCancelled, "frame %d (%s): aborted on request", i, role);
    Result<hal::StereoFrame> got = camera.Acquire(clock.DeadlineIn(config_.frame_timeout_ms));
    if (!got.ok()) return got.status().WithContext("frame %d (%s): ", i, role);
    const hal::StereoFrame frame = *got;
    Status s;
    if (i == 0) {
      r->first_sequence = frame.info.sequence;
    } else if (devices_.free_running && frame.info.sequence > last) {
      r->skipped_frames += static_cast<int>(frame.info.sequence - last - 1);
    } else if (devices_.free_running) {
      s = Status::Error(Code::kDataLoss, "frame %d: sequence went from %u back to %u", i, last, frame.info.sequence);
    } else if (frame.info.sequence != last + 1) {
      s = Status::Error(Code::kDataLoss, "frame %d: sequence jumped from %u to %u (frames lost)", i, last,
                        frame.info.sequence);
    }
    last = frame.info.sequence;
    if (s.ok() && plan_.frames[i].what != hal::Illumination::kDark) {
      for (int cam = 0; cam < 2 && s.ok(); ++cam) {
        int flat_value = -1;
        if (IsFlat(cam == 0 ? frame.left : frame.right, &flat_value))
          s = Status::Error(Code::kDataLoss,
                            "frame %d (%s): %s image is flat (every sampled pixel %d): sensor, trigger or "
                            "projector fault",
                            i, role, cam == 0 ? "left" : "right", flat_value);
      }
    }
    // The next frame exposes while this one is rectified.
    if (s.ok() && i + 1 < plan_.count) {
      s = Expose(i + 1, clock.DeadlineIn(config_.frame_timeout_ms));
      if (!s.ok()) s = s.WithContext("frame %d (%s): ", i + 1, hal::IlluminationName(plan_.frames[i + 1].what));
    }
    if (s.ok()) {
      const hal::TimeNs t0 = clock.Now();
      if (raw_) {
        CopyImage(frame.left, raw_[2 * i].view());
        CopyImage(frame.right, raw_[2 * i + 1].view());
      }
      rectifying_ = frame;
      rectifying_index_ = i;
      executor_->Run(2, RectifyTask, this);
      for (int cam = 0; cam < 2 && s.ok(); ++cam)
        if (!rectify_status_[cam].ok()) s = rectify_status_[cam].WithContext("frame %d: ", i);
      rectify_ns += clock.Now() - t0;
    }
    const Status released = camera.Release(frame);
    if (!s.ok()) return s;
    SH_TRY(released.WithContext("frame %d: ", i));
  }
  r->frames = plan_.count;
  r->ms.rectify = static_cast<double>(rectify_ns) / hal::kNsPerMs;
  r->ms.capture = static_cast<double>(clock.Now() - t_start - rectify_ns) / hal::kNsPerMs;
  return Status::Ok();
}

Status ScanEngine::Scan(ScanReport* report) {
  ScanReport scratch;
  ScanReport& r = report ? *report : scratch;
  r = ScanReport{};
  if (state_ == State::kUnconfigured)
    return Status::Error(Code::kFailedPrecondition, "scan: engine not configured");
  if (!devices_.camera->started()) SH_TRY(Start());
  hal::Clock& clock = *devices_.clock;
  r.scan_id = next_scan_id_++;
  const hal::TimeNs t_start = clock.Now();

  state_ = State::kCapturing;
  if (Status s = Capture(&r); !s.ok()) return s.code() == Code::kCancelled ? Cancelled(s) : Fail(s);
  if (progress_) {
    progress_(progress_ctx_, "capture", r.ms.capture);
    progress_(progress_ctx_, "rectify", r.ms.rectify);
  }

  state_ = State::kProcessing;
  int n = 0;
  for (int i = 0; i < plan_.count; ++i) {
    if (plan_.frames[i].what != hal::Illumination::kPattern) continue;
    match_left_[n] = rect_[2 * i].view();
    match_right_[n] = rect_[2 * i + 1].view();
    ++n;
  }
  const int uniform = plan_.Find(hal::Illumination::kUniform);
  const Gray8 gray = rect_[2 * (uniform >= 0 ? uniform : 0)].view();
  // Seam features need the uniformly lit pair; without one there are no butt seams.
  const Gray8 gray_right = uniform >= 0 ? rect_[2 * uniform + 1].view() : Gray8{};
  if (Status s = pipeline_.Run({match_left_.data(), static_cast<std::size_t>(n)},
                               {match_right_.data(), static_cast<std::size_t>(n)}, gray, gray_right, &r);
      !s.ok())
    return s.code() == Code::kCancelled ? Cancelled(s) : Fail(s);
  r.ms.total = static_cast<double>(clock.Now() - t_start) / hal::kNsPerMs;
  state_ = State::kIdle;
  return Status::Ok();
}

}  // namespace seamhead::fw
