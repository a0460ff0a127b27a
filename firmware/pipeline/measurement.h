// The measurement pipeline: what the head computes from the rectified
// frames of one scan — normalized SSSD matching, speckle filter,
// edge-preserving smoothing, disparity -> points in the robot frame (a list
// and an organized grid), the triangle mesh, and the workpiece model
// (segmentation into surfaces, plane / cylinder / quadric fits), the weld
// seams (algo/seam_extract.h) and, for a job with a taught seam, its offset
// and the fit-up go/no-go. Stages are timed in the report. Configure()
// allocates every buffer; Run() allocates nothing.
#pragma once

#include <atomic>

#include <Eigen/Core>
#include <memory>
#include <span>

#include "algo/calibration.h"
#include "algo/core/executor.h"
#include "algo/core/image.h"
#include "algo/diffusion.h"
#include "algo/mesh.h"
#include "algo/point_grid.h"
#include "algo/seam_extract.h"
#include "algo/seam_offset.h"
#include "algo/seam_path.h"
#include "algo/speckle.h"
#include "algo/sssd.h"
#include "algo/triangulate.h"
#include "algo/workpiece_model.h"
#include "firmware/engine/scan_config.h"
#include "hal/clock.h"

namespace seamhead::fw {

// Called after each stage with its name and duration (ms). May be null.
using ProgressFn = void (*)(void* context, const char* stage, double ms);

class MeasurementPipeline {
 public:
  // Images of width x height, `pattern_frames` pattern pairs per scan;
  // robot_from_rect maps the rectified left camera frame to the robot frame.
  // Refuses a working range within which the patterns, cast by a projector
  // `projector_width` px wide (0: unknown), repeat (CheckPatternAlias).
  Status Configure(const Rectification& rect, const Eigen::Matrix4d& robot_from_rect, int width, int height,
                   int pattern_frames, const ScanConfig& config, Executor* executor, hal::Clock* clock,
                   int projector_width = 0);
  // left[t], right[t]: rectified pattern frames; gray: the rectified left
  // image whose intensity colours the points; gray_right: the right one
  // (uniformly lit frames: the seam features are found in both; empty: no
  // butt seams). Fills the report's figures. No allocation.
  Status Run(std::span<const Gray8> left, std::span<const Gray8> right, Gray8 gray, Gray8 gray_right,
             ScanReport* report);

  // Where the points go (rectified left camera -> robot), e.g. after a new
  // flange pose. Does not allocate.
  void SetRobotFromRect(const Eigen::Matrix4d& robot_from_rect);
  // A flag another thread sets to abort the scan: Run() checks it between stages and returns kCancelled.
  void SetCancelFlag(const std::atomic<bool>* flag) { cancel_ = flag; }
  void SetProgress(ProgressFn fn, void* context) {
    progress_ = fn;
    progress_ctx_ = context;
  }

  ImageView<const float> disparity() const { return disparity_.view(); }
  const PointBuffer& points() const { return points_; }
  // The points on the rectified left grid (NaN where none), robot frame, mm.
  PointGrid grid() const { return {grid_.get(), width_, height_}; }
  const GridMesher& mesh() const { return mesher_; }
  std::span<const Primitive> primitives() const;
  // Segment labels per rectified left pixel (0: none); empty when the model is off.
  ImageView<const std::int32_t> labels() const;
  // The seams of the last scan (empty when seams are off).
  const SeamSet& seams() const { return seams_; }
  const SeamExtractor& seam_extractor() const { return seam_extractor_; }
  const SssdConfig& matcher_config() const { return matcher_.config(); }
  // Why the matcher left each rectified left pixel without a disparity
  // (Rejection; kNone also where the speckle filter removed it afterwards).
  ImageView<const std::uint8_t> rejections() const { return matcher_.reasons(); }
  // The mesh settings the last Run() used (the scan's, with the viewpoint of SetRobotFromRect).
  const MeshConfig& mesh_config() const { return config_.mesh; }
  const Eigen::Matrix4d& robot_from_rect() const { return robot_from_rect_; }

 private:
  double Stage(const char* name, hal::TimeNs since);
  void CheckFitUp(ScanReport* report);

  ScanConfig config_;
  int width_ = 0, height_ = 0;
  Rectification rect_;
  Eigen::Matrix4d robot_from_rect_ = Eigen::Matrix4d::Identity();
  Executor* executor_ = nullptr;
  hal::Clock* clock_ = nullptr;
  SssdMatcher matcher_;
  SpeckleFilter speckle_;
  DisparityDiffusion diffusion_;
  GridMesher mesher_;
  WorkpieceModel workpiece_;
  SeamExtractor seam_extractor_;
  SeamSet seams_;
  SeamOffsetEstimator seam_offset_;
  std::unique_ptr<Eigen::Vector3d[]> seam_xyz_;  // one seam's path positions, for the offset
  std::unique_ptr<float[]> grid_;
  Image<float> disparity_;
  std::unique_ptr<float[]> xyz_;
  std::unique_ptr<std::uint8_t[]> gray_;
  std::unique_ptr<std::int32_t[]> pixel_;
  PointBuffer points_;
  const std::atomic<bool>* cancel_ = nullptr;
  ProgressFn progress_ = nullptr;
  void* progress_ctx_ = nullptr;
};

// Disparity search window implied by a working range (depth in mm).
Status DisparityRange(const Rectification& rect, double near_mm, double far_mm, int* min_disparity,
                      int* num_disparities);

}  // namespace seamhead::fw
