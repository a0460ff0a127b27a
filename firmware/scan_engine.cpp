#include "firmware/scan_engine.h"

#include <chrono>
#include <cmath>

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

double MsSince(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace

int FramePlan::patterns() const {
  int n = 0;
  for (int i = 0; i < count; ++i) n += frames[i].what == hal::Illumination::kPattern;
  return n;
}

int FramePlan::Find(hal::Illumination what) const {
  for (int i = 0; i < count; ++i)
    if (frames[i].what == what) return i;
  return -1;
}

FramePlan MakeFramePlan(int pattern_frames, bool uniform, bool dark) {
  FramePlan p;
  for (int i = 0; i < pattern_frames && p.count < limits::kMaxFramesPerScan; ++i)
    p.frames[p.count++] = {hal::Illumination::kPattern, i};
  if (uniform && p.count < limits::kMaxFramesPerScan) p.frames[p.count++] = {hal::Illumination::kUniform, 0};
  if (dark && p.count < limits::kMaxFramesPerScan) p.frames[p.count++] = {hal::Illumination::kDark, 0};
  return p;
}

const char* RoleName(hal::Illumination what) {
  switch (what) {
    case hal::Illumination::kPattern:
      return "pattern";
    case hal::Illumination::kUniform:
      return "uniform";
    case hal::Illumination::kDark:
      return "dark";
  }
  return "?";
}

Status DisparityRange(const Rectification& rect, double near_mm, double far_mm, int* min_disparity,
                      int* num_disparities) {
  if (!(near_mm > 0) || !(far_mm > near_mm))
    return Status::Error(Code::kOutOfRange, "working range [%g, %g] mm: need 0 < near < far", near_mm,
                         far_mm);
  constexpr int kMargin = 2;  // px beyond the range so the parabola has both neighbours
  const int lo = static_cast<int>(std::floor(rect.DisparityAt(far_mm))) - kMargin;
  const int hi = static_cast<int>(std::ceil(rect.DisparityAt(near_mm))) + kMargin;
  if (hi - lo + 1 > limits::kMaxDisparities)
    return Status::Error(Code::kOutOfRange,
                         "working range [%g, %g] mm needs %d disparities, the matcher holds %d", near_mm,
                         far_mm, hi - lo + 1, limits::kMaxDisparities);
  *min_disparity = lo;
  *num_disparities = hi - lo + 1;
  return Status::Ok();
}

Status ScanEngine::Configure(const StereoCalibration& calib, const Rectification& rect,
                             const ScanConfig& config, const FramePlan& plan, hal::StereoCamera& camera,
                             hal::Projector& projector, hal::DigitalOut& trigger, Executor* executor) {
  state_ = State::kUnconfigured;
  executor_ = executor ? executor : &serial_;
  const int w = calib.width, h = calib.height;
  if (camera.width() != w || camera.height() != h)
    return Status::Error(Code::kInvalidArgument, "camera delivers %dx%d but calibration is %dx%d",
                         camera.width(), camera.height(), w, h);
  if (plan.count < 1 || plan.count > limits::kMaxFramesPerScan)
    return Status::Error(Code::kOutOfRange, "frame plan has %d frames (1..%d)", plan.count,
                         limits::kMaxFramesPerScan);
  if (plan.patterns() < 2)
    return Status::Error(Code::kInvalidArgument, "frame plan has %d pattern frames, need 2 or more",
                         plan.patterns());
  calib_ = calib;
  rect_geom_ = rect;
  config_ = config;
  plan_ = plan;
  camera_ = &camera;
  projector_ = &projector;
  trigger_ = &trigger;

  // Patterns into projector memory.
  SH_TRY(ValidateSawtooth(config.patterns));
  if (projector.width() > 0) {
    Image<std::uint8_t> pat[limits::kMaxPatternFrames];
    Gray8 views[limits::kMaxPatternFrames];
    const int n = SawtoothFrameCount(config.patterns);
    for (int i = 0; i < n; ++i) {
      pat[i].Allocate(projector.width(), projector.height());
      SH_TRY(RenderSawtoothFrame(config.patterns, i, pat[i].view()));
      views[i] = pat[i].view();
    }
    SH_TRY(projector.LoadPatterns({views, static_cast<std::size_t>(n)}));
  }

  raw_ = std::make_unique<Image<std::uint8_t>[]>(2 * plan.count);
  rect_ = std::make_unique<Image<std::uint8_t>[]>(2 * plan.count);
  for (int i = 0; i < 2 * plan.count; ++i) {
    raw_[i].Allocate(w, h);
    rect_[i].Allocate(w, h);
  }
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
  SssdConfig mc = config.matcher;
  SH_TRY(DisparityRange(rect, config.near_mm, config.far_mm, &mc.min_disparity, &mc.num_disparities));
  SH_TRY(matcher_.Configure(w, h, plan.patterns(), mc, 4 * executor_->concurrency()));
  disparity_.Allocate(w, h);
  SH_TRY(speckle_.Configure(w, h));
  const std::size_t px = static_cast<std::size_t>(w) * h;
  xyz_ = std::make_unique<float[]>(3 * px);
  gray_ = std::make_unique<std::uint8_t[]>(px);
  pixel_ = std::make_unique<std::int32_t[]>(px);
  points_ = PointBuffer{xyz_.get(), gray_.get(), pixel_.get(), static_cast<int>(px), 0};
  Eigen::Matrix4d cam_from_rect = Eigen::Matrix4d::Identity();
  cam_from_rect.topLeftCorner<3, 3>() = rect.R1.transpose();
  robot_from_rect_ = calib.robot_from_cam * cam_from_rect;
  state_ = State::kIdle;
  return Status::Ok();
}

Status ScanEngine::Capture(ScanReport* report) {
  SH_TRY(camera_->Start());
  std::uint32_t last = 0;
  for (int i = 0; i < plan_.count; ++i) {
    const FrameRole& role = plan_.frames[i];
    Status s = projector_->Select(role.what, role.index);
    if (s.ok()) s = trigger_->Pulse();
    if (!s.ok()) {
      (void)camera_->Stop();
      return s.WithContext("frame %d (%s): ", i, RoleName(role.what));
    }
    Result<hal::FrameInfo> info =
        camera_->Retrieve(raw_[2 * i].view(), raw_[2 * i + 1].view(), config_.frame_timeout_ms);
    if (!info.ok()) {
      (void)camera_->Stop();
      return info.status().WithContext("frame %d (%s): ", i, RoleName(role.what));
    }
    if (i == 0) {
      report->first_sequence = info->sequence;
    } else if (info->sequence != last + 1) {
      (void)camera_->Stop();
      return Status::Error(Code::kDataLoss, "frame %d: sequence jumped from %u to %u (frames lost)", i, last,
                           info->sequence);
    }
    last = info->sequence;
    if (role.what != hal::Illumination::kDark) {
      for (int cam = 0; cam < 2; ++cam) {
        int flat_value = -1;
        if (IsFlat(raw_[2 * i + cam].view(), &flat_value)) {
          (void)camera_->Stop();
          return Status::Error(Code::kDataLoss,
                               "frame %d (%s): %s image is flat (every sampled pixel %d): sensor, trigger or "
                               "projector fault",
                               i, RoleName(role.what), cam == 0 ? "left" : "right", flat_value);
        }
      }
    }
  }
  report->frames = plan_.count;
  return camera_->Stop();
}

void ScanEngine::RectifyTask(void* self, int index) {
  ScanEngine* e = static_cast<ScanEngine*>(self);
  e->rectify_status_[index] = e->remap_[index % 2].Apply(e->raw_[index].view(), e->rect_[index].view());
}

Status ScanEngine::Scan(ScanReport* report) {
  if (state_ == State::kUnconfigured)
    return Status::Error(Code::kFailedPrecondition, "scan: engine not configured");
  ScanReport r;
  r.scan_id = next_scan_id_++;
  const auto t_start = std::chrono::steady_clock::now();

  state_ = State::kCapturing;
  auto t0 = std::chrono::steady_clock::now();
  if (Status s = Capture(&r); !s.ok()) return Fail(s);
  r.ms.capture = MsSince(t0);
  Progress("capture", r.ms.capture);

  state_ = State::kRectifying;
  t0 = std::chrono::steady_clock::now();
  executor_->Run(2 * plan_.count, RectifyTask, this);
  for (int i = 0; i < 2 * plan_.count; ++i)
    if (!rectify_status_[i].ok()) return Fail(rectify_status_[i].WithContext("frame %d: ", i / 2));
  r.ms.rectify = MsSince(t0);
  Progress("rectify", r.ms.rectify);

  state_ = State::kMatching;
  t0 = std::chrono::steady_clock::now();
  int n = 0;
  for (int i = 0; i < plan_.count; ++i) {
    if (plan_.frames[i].what != hal::Illumination::kPattern) continue;
    match_left_[n] = rect_[2 * i].view();
    match_right_[n] = rect_[2 * i + 1].view();
    ++n;
  }
  if (Status s = matcher_.Match({match_left_.data(), static_cast<std::size_t>(n)},
                                {match_right_.data(), static_cast<std::size_t>(n)}, disparity_.view(),
                                &r.match, executor_);
      !s.ok())
    return Fail(s);
  r.ms.match = MsSince(t0);
  Progress("match", r.ms.match);

  state_ = State::kFiltering;
  t0 = std::chrono::steady_clock::now();
  if (config_.speckle_min_region_px > 0) {
    if (Status s = speckle_.Apply(disparity_.view(), config_.speckle_min_region_px,
                                  static_cast<float>(config_.speckle_max_step_px), &r.speckle_removed);
        !s.ok())
      return Fail(s);
  }
  r.ms.filter = MsSince(t0);
  Progress("filter", r.ms.filter);

  state_ = State::kTriangulating;
  t0 = std::chrono::steady_clock::now();
  const int uniform = plan_.Find(hal::Illumination::kUniform);
  const Gray8 gray = rect_[2 * (uniform >= 0 ? uniform : 0)].view();
  if (Status s = DisparityToPoints(disparity_.view(), gray, rect_geom_.Q, robot_from_rect_, &points_);
      !s.ok())
    return Fail(s);
  r.ms.triangulate = MsSince(t0);
  Progress("triangulate", r.ms.triangulate);

  r.valid_points = points_.count;
  r.ms.total = MsSince(t_start);
  state_ = State::kIdle;
  if (report) *report = r;
  return Status::Ok();
}

}  // namespace seamhead::fw
