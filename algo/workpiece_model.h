// Workpiece model of one scan: segments the organized point grid (algo/segmentation.h), then fits
// each region with the primitive that explains it best — a plane (algo/fit_plane.h) if its rms is
// within plane_max_rms_mm; else a cylinder (algo/fit_cylinder.h) if its rms is within
// cylinder_max_rms_mm and below the plane's rms / cylinder_gain; else a general quadric
// (algo/fit_quadric.h). Fits use a strided sample of at most max_fit_points pixels of the region;
// inlier counts, a plane's rectangle (algo/min_area_rect.h, over the inliers' row and column
// extremes) and a cylinder's length use all of its pixels. Robot frame, mm. Configure() allocates,
// Run() does not.
#pragma once

#include <Eigen/Core>
#include <memory>
#include <span>

#include "algo/core/status.h"
#include "algo/fit_cylinder.h"
#include "algo/fit_quadric.h"
#include "algo/fit_robust.h"
#include "algo/min_area_rect.h"
#include "algo/point_grid.h"
#include "algo/primitives.h"
#include "algo/segmentation.h"

namespace seamhead {

struct WorkpieceConfig {
  SegmentationConfig segmentation;
  RobustOptions robust;  // plane fits
  CylinderOptions cylinder;
  QuadricOptions quadric;
  double plane_max_rms_mm = 0.5;
  double cylinder_max_rms_mm = 1.0;
  double cylinder_gain = 2.0;   // a cylinder must reduce the plane's rms by this factor, >= 1
  int max_fit_points = 20000;   // [100, limits::kMaxFitPoints]
  int min_region_pixels = 200;  // smaller regions get no primitive
  bool has_viewpoint = false;   // plane normals are turned toward the viewpoint (camera centre)
  Eigen::Vector3d viewpoint_mm = Eigen::Vector3d::Zero();
};

Status ValidateWorkpieceConfig(const WorkpieceConfig& config);

struct WorkpieceStats {
  SegmentationStats segmentation;
  int planes = 0, cylinders = 0, quadrics = 0, unfitted = 0;
};

class WorkpieceModel {
 public:
  Status Configure(int width, int height, const WorkpieceConfig& config);
  // SegmentSurfaces() then FitPrimitives(); the two halves are public so callers can time them.
  Status Run(const PointGrid& grid, WorkpieceStats* stats = nullptr);
  Status SegmentSurfaces(const PointGrid& grid, WorkpieceStats* stats = nullptr);
  Status FitPrimitives(const PointGrid& grid, WorkpieceStats* stats = nullptr);
  // Plane normals are turned toward this point (the camera centre, robot frame, mm) from now on.
  void SetViewpoint(const Eigen::Vector3d& viewpoint_mm);

  std::span<const Primitive> primitives() const {
    return {primitive_.get(), static_cast<std::size_t>(count_)};
  }
  const Segmenter& segmenter() const { return segmenter_; }

 private:
  void Gather(const PointGrid& grid, const Segment& s, int* points, int* normals);
  void FinishPlane(const PointGrid& grid, const Segment& s, double threshold, Primitive* p);
  void FinishCylinder(const PointGrid& grid, const Segment& s, double threshold, Primitive* p);
  void FinishQuadric(const PointGrid& grid, const Segment& s, const QuadricFit& q, Primitive* p);

  WorkpieceConfig config_;
  int width_ = 0, height_ = 0, count_ = 0;
  bool segmented_ = false;
  Segmenter segmenter_;
  MinAreaRectangle rectangle_;
  std::unique_ptr<Primitive[]> primitive_;               // limits::kMaxPrimitives
  std::unique_ptr<Eigen::Vector3d[]> points_, normals_;  // max_fit_points
  std::unique_ptr<Eigen::Vector3d[]> screen_;            // a small sample for the first cylinder trial
  std::unique_ptr<Eigen::Vector3d[]> outline_;           // 2 * (width + height)
  std::unique_ptr<int[]> column_top_, column_bottom_;    // width
};

}  // namespace seamhead
