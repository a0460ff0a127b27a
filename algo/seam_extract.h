// The weld seams of one scan, from the rectified uniformly lit frames, the dense point grid and the
// workpiece model (algo/seam_path.h for what comes out):
// * butt seams (a visible gap): 2-D seam features in the left and right image (algo/seam_features.h),
//   matched along rectified rows and triangulated, each point checked against the dense surface on both
//   sides (algo/seam_stereo.h); a point is moved to midway between the two sides' surfaces, planes fitted
//   over its neighbouring rows (the gap centre at the plate surface), its mismatch is their height
//   difference along the mean normal, its gap width the distance across the seam of the two sides'
//   surfaces extrapolated to the gap edges; pieces are split where points are missing for more than
//   max_hole_mm;
// * gapless seams from pairs of fitted surfaces: plane ∩ plane at an inside corner (fillet), cylinder ∩
//   cylinder (saddle), and the corner under the edge of a plate lying on a parallel plate (lap,
//   algo/seam_lap.h); each kept where the left image sees both surfaces near the curve (their labels within
//   seen_px of its projection, and the grid there within seen_mm of it: not occluded);
// * every seam piece: a smoothed cubic B-spline (algo/bspline.h), resampled every spacing_mm along arc
//   length; path points get the curve's tangent, the normals of the surfaces on both sides (fitted
//   primitives where the side's pixels belong to one, else the local grid normal), and for butt seams the
//   gap, mismatch and quality of the measured points near them. Butt paths along a gapless seam (a shadow
//   line beside a step) are dropped as duplicates. Paths run toward increasing rectified rows.
// Side a of a seam lies in the direction tangent x normal from the path (normal: the mean of the two
// sides', toward the head): for a path running down the image, the image-left side.
// Robot frame, mm; px. Configure() allocates; the calls allocate nothing.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <memory>
#include <span>

#include "algo/bspline.h"
#include "algo/core/executor.h"
#include "algo/core/image.h"
#include "algo/core/status.h"
#include "algo/point_grid.h"
#include "algo/primitives.h"
#include "algo/seam_features.h"
#include "algo/seam_intersect.h"
#include "algo/seam_lap.h"
#include "algo/seam_path.h"
#include "algo/seam_stereo.h"

namespace seamhead {

struct SeamExtractConfig {
  bool butt = true;     // seams with a visible gap
  bool gapless = true;  // fillet, lap and saddle seams from the workpiece model
  // Gaps fainter than the detector's default contrast still count: a pipe's flank is dimly lit.
  SeamFeatureConfig features = [] {
    SeamFeatureConfig f;
    f.min_contrast = 15;
    return f;
  }();
  SeamStereoConfig stereo;
  SeamSurfaceConfig surface;
  bool require_surface = true;    // butt: drop points without measured surface on both sides (shadows)
  BSplineFitConfig curve;
  double spacing_mm = 1;          // path point spacing along arc length, [0.1, 100]
  int min_points = 20;            // butt: 3-D points a piece needs
  double max_hole_mm = 4;         // butt: a piece is split where consecutive points are farther apart
  double min_length_mm = 10;      // shorter paths are dropped
  IntersectionConfig intersection;
  double min_fillet_angle_deg = 30;  // plane pairs at a larger angle (and an inside corner): fillet
  double min_saddle_angle_deg = 20;  // cylinder pairs whose axes cross at a larger angle: saddle
  int min_surface_points = 1500;     // smaller primitives bound no seam
  int seen_px = 6;                   // gapless: both surfaces' labels within this of the curve's pixel
  double seen_mm = 4;                // and the grid point there this close to the curve
  LapConfig lap;
  double duplicate_mm = 3;  // butt paths whose mean distance to a gapless seam is less: dropped
};

Status ValidateSeamExtractConfig(const SeamExtractConfig& config);

struct SeamExtractStats {
  SeamDetectStats left, right;
  SeamMatchStats match;
  int triangulation_skipped = 0;
  SeamSurfaceStats surface;
  int butt = 0, fillet = 0, lap = 0, saddle = 0;  // seams written
  int dropped_short = 0;                          // pieces shorter than min_points / min_length_mm
  int dropped_duplicate = 0;                      // butt paths along a gapless seam
  int overflow = 0;                               // seams or path points beyond the output's capacity
};

// The rectified geometry the seam stages need.
struct SeamGeometry {
  Eigen::Matrix4d Q = Eigen::Matrix4d::Identity();                 // rectified left: (x, y, d, 1) -> point
  Eigen::Matrix<double, 3, 4> P1 = Eigen::Matrix<double, 3, 4>::Zero();  // rectified left projection
  Eigen::Matrix4d robot_from_rect = Eigen::Matrix4d::Identity();
};

class SeamExtractor {
 public:
  Status Configure(int width, int height, const SeamExtractConfig& config);
  // Normals are turned toward this point (the camera centre, robot frame, mm).
  void SetViewpoint(const Eigen::Vector3d& viewpoint_mm) {
    viewpoint_ = viewpoint_mm;
    lap_.SetViewpoint(viewpoint_mm);
  }

  // The three stages, in order (public so the caller can time them). Detect: 2-D features of both images
  // (concurrently when the executor has two threads). Measure: stereo matching, triangulation, surface check.
  // BuildPaths: gapless seams and every seam's curve and path into `out` (cleared first).
  Status Detect(Gray8 left, Gray8 right, Executor* executor, SeamExtractStats* stats);
  Status Measure(const SeamGeometry& geometry, const PointGrid& grid, SeamExtractStats* stats);
  Status BuildPaths(const SeamGeometry& geometry, const PointGrid& grid, ImageView<const std::int32_t> labels,
                    std::span<const Primitive> primitives, SeamSet* out, SeamExtractStats* stats);

  const SeamPieces2D& left_pieces() const { return pieces_[0]; }
  const SeamPieces2D& right_pieces() const { return pieces_[1]; }
  const SeamPoints3D& points() const { return points_; }
  const SeamExtractConfig& config() const { return config_; }

 private:
  struct DetectJob;
  static void DetectTask(void* job, int camera);
  Status AddPath(std::span<const Eigen::Vector3d> curve_points, SeamType type, SeamSet* out,
                 SeamExtractStats* stats, Seam** seam);
  void RefineButtPoints(const PointGrid& grid, ImageView<const std::int32_t> labels,
                        std::span<const Primitive> primitives, std::span<const SeamPoint3D> run);
  void ButtAttributes(const PointGrid& grid, ImageView<const std::int32_t> labels,
                      std::span<const Primitive> primitives, std::span<const SeamPoint3D> source, Seam* seam,
                      SeamSet* out);
  void GaplessAttributes(std::span<const Primitive> primitives, int a, int b, SeamType type, Seam* seam,
                         SeamSet* out);
  Status AddGapless(const SeamGeometry& geometry, const PointGrid& grid, ImageView<const std::int32_t> labels,
                    std::span<const Primitive> primitives, SeamSet* out, SeamExtractStats* stats);
  Eigen::Vector3d SurfaceNormal(const PointGrid& grid, ImageView<const std::int32_t> labels,
                                std::span<const Primitive> primitives, int x, int y,
                                const Eigen::Vector3d& at_mm) const;

  SeamExtractConfig config_;
  int width_ = 0, height_ = 0;
  Eigen::Vector3d viewpoint_ = Eigen::Vector3d::Zero();
  SeamDetector2D detector_[2];
  SeamPieces2D pieces_[2];
  SeamDetectStats detect_stats_[2];
  Status detect_status_[2];
  SeamMatches matches_;
  SeamPoints3D points_;
  BSplineFitter fitter_;
  BSplineCurve curve_;
  std::unique_ptr<Eigen::Vector3d[]> fit_points_;  // limits::kMaxSeamPoints
  std::unique_ptr<double[]> mismatch_;             // per point of the butt run being built
  std::unique_ptr<PathSample[]> samples_;          // limits::kMaxSeamPathPoints
  IntersectionCurve intersection_;
  LapSeamFinder lap_;
  std::unique_ptr<int[]> primitive_of_label_;  // label -> primitive index, -1
  int label_capacity_ = 0;
};

}  // namespace seamhead
