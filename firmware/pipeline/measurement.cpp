#include "firmware/pipeline/measurement.h"

#include <cmath>

#include "config/limits.h"

namespace seamhead::fw {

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

Status MeasurementPipeline::Configure(const Rectification& rect, const Eigen::Matrix4d& robot_from_rect,
                                      int w, int h, int pattern_frames, const ScanConfig& config,
                                      Executor* executor, hal::Clock* clock) {
  if (!executor || !clock)
    return Status::Error(Code::kInvalidArgument, "pipeline: needs an executor and a clock");
  config_ = config;
  width_ = w;
  height_ = h;
  rect_ = rect;
  executor_ = executor;
  clock_ = clock;
  SH_TRY(ValidateDiffusionConfig(config.smoothing));
  SH_TRY(ValidateMeshConfig(config.mesh));
  SH_TRY(ValidateWorkpieceConfig(config.workpiece));
  SssdConfig mc = config.matcher;
  SH_TRY(DisparityRange(rect, config.near_mm, config.far_mm, &mc.min_disparity, &mc.num_disparities));
  SH_TRY(matcher_.Configure(w, h, pattern_frames, mc, 4 * executor->concurrency()));
  disparity_.Allocate(w, h);
  SH_TRY(speckle_.Configure(w, h));
  const std::size_t px = static_cast<std::size_t>(w) * h;
  xyz_ = std::make_unique<float[]>(3 * px);
  gray_ = std::make_unique<std::uint8_t[]>(px);
  pixel_ = std::make_unique<std::int32_t[]>(px);
  points_ = PointBuffer{xyz_.get(), gray_.get(), pixel_.get(), static_cast<int>(px), 0};
  grid_ = std::make_unique<float[]>(3 * px);
  SH_TRY(diffusion_.Configure(w, h));
  if (config.mesh_enabled) SH_TRY(mesher_.Configure(w, h));
  if (config.workpiece_enabled) SH_TRY(workpiece_.Configure(w, h, config_.workpiece));
  SetRobotFromRect(robot_from_rect);
  return Status::Ok();
}

void MeasurementPipeline::SetRobotFromRect(const Eigen::Matrix4d& robot_from_rect) {
  robot_from_rect_ = robot_from_rect;
  // The camera centre in the robot frame: where depth jumps are measured
  // from and where plane normals point.
  const Eigen::Vector3d eye = robot_from_rect.topRightCorner<3, 1>();
  config_.mesh.has_viewpoint = true;
  config_.mesh.viewpoint_mm = eye.cast<float>();
  workpiece_.SetViewpoint(eye);
}

std::span<const Primitive> MeasurementPipeline::primitives() const {
  if (!config_.workpiece_enabled) return {};
  return workpiece_.primitives();
}

ImageView<const std::int32_t> MeasurementPipeline::labels() const {
  if (!config_.workpiece_enabled) return {};
  return workpiece_.segmenter().labels();
}

double MeasurementPipeline::Stage(const char* name, hal::TimeNs since) {
  const double ms = static_cast<double>(clock_->Now() - since) / hal::kNsPerMs;
  if (progress_) progress_(progress_ctx_, name, ms);
  return ms;
}

Status MeasurementPipeline::Run(std::span<const Gray8> left, std::span<const Gray8> right, Gray8 gray,
                                ScanReport* r) {
  if (!clock_) return Status::Error(Code::kFailedPrecondition, "pipeline: not configured");
  points_.count = 0;
  hal::TimeNs t0 = clock_->Now();
  SH_TRY(matcher_.Match(left, right, disparity_.view(), &r->match, executor_));
  r->ms.match = Stage("match", t0);

  t0 = clock_->Now();
  r->speckle_removed = 0;
  if (config_.speckle_min_region_px > 0)
    SH_TRY(speckle_.Apply(disparity_.view(), config_.speckle_min_region_px,
                          static_cast<float>(config_.speckle_max_step_px), &r->speckle_removed));
  r->ms.filter = Stage("filter", t0);

  if (config_.smoothing.enabled) {
    t0 = clock_->Now();
    SH_TRY(diffusion_.Apply(disparity_.view(), config_.smoothing));
    r->ms.smooth = Stage("smooth", t0);
  }

  t0 = clock_->Now();
  SH_TRY(DisparityToPoints(disparity_.view(), gray, rect_.Q, robot_from_rect_, &points_));
  SH_TRY(ScatterToGrid(points_, width_, height_, grid_.get()));
  r->ms.triangulate = Stage("triangulate", t0);
  r->valid_points = points_.count;

  if (config_.mesh_enabled) {
    t0 = clock_->Now();
    SH_TRY(mesher_.Build(grid(), config_.mesh));
    r->mesh_vertices = mesher_.vertex_count();
    r->mesh_faces = mesher_.face_count();
    r->ms.mesh = Stage("mesh", t0);
  }
  if (config_.workpiece_enabled) {
    t0 = clock_->Now();
    SH_TRY(workpiece_.SegmentSurfaces(grid(), &r->workpiece));
    r->ms.segment = Stage("segment", t0);
    t0 = clock_->Now();
    SH_TRY(workpiece_.FitPrimitives(grid(), &r->workpiece));
    r->ms.fit = Stage("fit", t0);
  }
  return Status::Ok();
}

}  // namespace seamhead::fw
