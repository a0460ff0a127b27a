#include "firmware/pipeline/measurement.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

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
                                      Executor* executor, hal::Clock* clock, int projector_width) {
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
  SH_TRY(CheckPatternAlias(config.patterns, projector_width, mc.num_disparities, mc.window_radius,
                           config.near_mm, config.far_mm));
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
  if (config.seams_enabled) {
    SH_TRY(seam_extractor_.Configure(w, h, config_.seams));
    SH_TRY(seams_.Configure());
    if (config.fit_up.taught_points > 0) {
      if (config.fit_up.taught_points < config.fit_up.offset.min_pairs || !config.fit_up.taught_mm)
        return Status::Error(Code::kInvalidArgument, "taught seam %s: %d points, need at least %d",
                             config.fit_up.taught_file.c_str(), config.fit_up.taught_points,
                             config.fit_up.offset.min_pairs);
      SH_TRY(ValidateSeamOffsetConfig(config.fit_up.offset));
      SH_TRY(seam_offset_.Configure(std::max(config.fit_up.taught_points, limits::kMaxSeamPathPoints)));
      seam_xyz_ = std::make_unique<Eigen::Vector3d[]>(limits::kMaxSeamPathPoints);
    }
  }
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
  seam_extractor_.SetViewpoint(eye);
}

std::span<const Primitive> MeasurementPipeline::primitives() const {
  if (!config_.workpiece_enabled) return {};
  return workpiece_.primitives();
}

ImageView<const std::int32_t> MeasurementPipeline::labels() const {
  if (!config_.workpiece_enabled) return {};
  return workpiece_.segmenter().labels();
}

namespace {
Status Continue(const std::atomic<bool>* cancel, const char* next) {
  if (cancel && cancel->load(std::memory_order_relaxed))
    return Status::Error(Code::kCancelled, "aborted on request before %s", next);
  return Status::Ok();
}
}  // namespace

double MeasurementPipeline::Stage(const char* name, hal::TimeNs since) {
  const double ms = static_cast<double>(clock_->Now() - since) / hal::kNsPerMs;
  if (progress_) progress_(progress_ctx_, name, ms);
  return ms;
}

Status MeasurementPipeline::Run(std::span<const Gray8> left, std::span<const Gray8> right, Gray8 gray,
                                Gray8 gray_right, ScanReport* r) {
  if (!clock_) return Status::Error(Code::kFailedPrecondition, "pipeline: not configured");
  points_.count = 0;
  hal::TimeNs t0 = clock_->Now();
  SH_TRY(matcher_.Match(left, right, disparity_.view(), &r->match, executor_));
  r->ms.match = Stage("match", t0);
  SH_TRY(Continue(cancel_, "filter"));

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
  SH_TRY(Continue(cancel_, "mesh"));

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
    SH_TRY(Continue(cancel_, "fit"));
    t0 = clock_->Now();
    SH_TRY(workpiece_.FitPrimitives(grid(), &r->workpiece));
    r->ms.fit = Stage("fit", t0);
  }
  seams_.clear();
  r->fit_up = FitUpReport{};
  SH_TRY(Continue(cancel_, "seams"));
  if (config_.seams_enabled) {
    const SeamGeometry geometry{rect_.Q, rect_.P1, robot_from_rect_};
    const bool butt = !gray.empty() && !gray_right.empty();
    t0 = clock_->Now();
    if (butt) SH_TRY(seam_extractor_.Detect(gray, gray_right, executor_, &r->seams));
    r->ms.seam_detect = Stage("seam_detect", t0);
    t0 = clock_->Now();
    if (butt) SH_TRY(seam_extractor_.Measure(geometry, grid(), &r->seams));
    r->ms.seam_match = Stage("seam_match", t0);
    t0 = clock_->Now();
    SH_TRY(seam_extractor_.BuildPaths(geometry, grid(), labels(), primitives(), &seams_, &r->seams));
    CheckFitUp(r);
    r->ms.seam_path = Stage("seam_path", t0);
  }
  return Status::Ok();
}

void MeasurementPipeline::CheckFitUp(ScanReport* r) {
  const FitUpConfig& job = config_.fit_up;
  FitUpReport& f = r->fit_up;
  if (job.taught_points <= 0) return;
  const std::span<const Eigen::Vector3d> taught{job.taught_mm.get(), static_cast<std::size_t>(job.taught_points)};
  // The measured seam nearest to the taught one (mean distance of its points to the taught points'
  // nearest, on a stride of the taught points).
  double best = INFINITY;
  for (int s = 0; s < static_cast<int>(seams_.seams().size()); ++s) {
    const std::span<const SeamPathPoint> path = seams_.points(seams_.seams()[s]);
    double sum = 0;
    int n = 0;
    for (std::size_t k = 0; k < path.size(); k += 4, ++n) {
      double d2 = INFINITY;
      for (const Eigen::Vector3d& t : taught) d2 = std::min(d2, (t - path[k].position_mm).squaredNorm());
      sum += std::sqrt(d2);
    }
    if (n > 0 && sum / n < best) {
      best = sum / n;
      f.seam = s;
    }
  }
  if (f.seam < 0) {
    std::snprintf(f.reason, sizeof f.reason, "no seam found to compare with the taught seam");
    return;
  }
  const Seam& seam = seams_.seams()[f.seam];
  const std::span<const SeamPathPoint> path = seams_.points(seam);
  for (std::size_t k = 0; k < path.size(); ++k) seam_xyz_[k] = path[k].position_mm;
  Result<SeamOffset> off = seam_offset_.Estimate(taught, {seam_xyz_.get(), path.size()}, job.offset);
  if (!off.ok()) {
    std::snprintf(f.reason, sizeof f.reason, "offset from the taught seam: %.60s", off.status().message());
    return;
  }
  f.checked = true;
  f.offset = off.value();
  bool gap_seen = false;
  double gmin = INFINITY, gmax = -INFINITY, mmax = 0;
  for (const SeamPathPoint& p : path) {
    if (std::isfinite(p.gap_mm)) {
      gmin = std::min(gmin, p.gap_mm);
      gmax = std::max(gmax, p.gap_mm);
      gap_seen = true;
    }
    if (std::isfinite(p.mismatch_mm) && seam.type == SeamType::kButt) mmax = std::max(mmax, std::abs(p.mismatch_mm));
  }
  f.gap_min_mm = gap_seen ? gmin : 0;
  f.gap_max_mm = gap_seen ? gmax : 0;
  f.mismatch_max_mm = mmax;
  if (gap_seen && gmax > job.max_gap_mm)
    std::snprintf(f.reason, sizeof f.reason, "gap %.2f mm wider than %.2f mm", gmax, job.max_gap_mm);
  else if (gap_seen && gmin < job.min_gap_mm)
    std::snprintf(f.reason, sizeof f.reason, "gap %.2f mm narrower than %.2f mm", gmin, job.min_gap_mm);
  else if (mmax > job.max_mismatch_mm)
    std::snprintf(f.reason, sizeof f.reason, "mismatch %.2f mm above %.2f mm", mmax, job.max_mismatch_mm);
  else if (f.offset.max_deviation_mm > job.max_deviation_mm)
    std::snprintf(f.reason, sizeof f.reason, "seam shape %.2f mm off the corrected taught path, more than %.2f mm",
                  f.offset.max_deviation_mm, job.max_deviation_mm);
  else
    f.go = true;
}

}  // namespace seamhead::fw
