// Range-image segmentation of an organized point grid (robot frame, mm) into surfaces, in the spirit of
// the USF range segmenter (Hoover et al. 1996, PAMI 18(7)): on the grid decimated by `step`, a local
// plane fit over (2r+1)^2 connected cells gives each cell a normal and an rms; regions grow from the
// most planar seeds over 4-connected cells whose normal is within max_angle_deg of the region's plane
// and whose point is within max_distance_mm of it; patches below min_patch_cells are dropped. Touching
// patches are then merged when their union is one plane (moments), one cylinder (algo/fit_cylinder.h:
// a pipe is one region, not a fan of strips) or one general quadric that is not a pair of planes
// (algo/fit_quadric.h); regions below min_region_cells are dropped, the largest limits::kMaxRegions
// kept. Finally every valid pixel of the full grid is labelled with the nearest surface among the
// regions of the cells around it, and the regions grow at full resolution over connected points within
// tolerance of their surface. Grid neighbours are connected when their points are at most max_jump_mm
// (cells) / pixel_max_jump_mm (pixels) apart: about step x pixel footprint / cos(steepest surface).
// Buffers are sized at Configure(); Run() allocates nothing.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <memory>

#include "algo/core/image.h"
#include "algo/core/status.h"
#include "algo/fit_cylinder.h"
#include "algo/fit_quadric.h"
#include "algo/point_grid.h"

namespace seamhead {

struct SegmentationConfig {
  int step = 4;                    // grid decimation, [1, 16]
  int normal_radius = 2;           // local plane fit over (2r+1)^2 cells, [1, 5]
  float max_jump_mm = 8.0f;        // cell neighbours farther apart are not connected
  float pixel_max_jump_mm = 2.0f;  // same for pixel neighbours (full-resolution labelling)
  float seed_max_rms_mm = 0.3f;    // local fit rms up to which a cell may seed a region
  float max_angle_deg = 10.0f;     // growing: cell normal vs the region's plane normal
  float max_distance_mm = 1.0f;    // growing: cell point vs the region's plane
  int min_patch_cells = 8;         // grown patches below this are dropped before merging
  int min_region_cells = 40;       // merged regions below this are dropped
  // Merging touching patches.
  float merge_plane_angle_deg = 3.0f;  // plane merge: normals within this
  float merge_plane_rms_mm = 0.4f;     // plane merge: rms of the union's plane at most this
  bool merge_cylinders = true;
  // Cylinder and quadric merges: each part's rms on the union's surface at most
  // min(merge_*_rms_mm, max(merge_floor_mm, merge_noise_factor x the parts' local-fit rms)).
  float merge_cylinder_rms_mm = 0.4f;
  float merge_noise_factor = 1.5f;
  float merge_floor_mm = 0.05f;
  float merge_cylinder_max_angle_deg = 60;  // only patches whose normals differ less are tried
  int merge_fit_points = 2048;              // points per cylinder trial (strided sample), [64, kMaxFitPoints]
  CylinderOptions cylinder;                 // radius range, flatness rules
  // Then touching patches on one general quadric (a dome, a bent sheet), not a pair of planes.
  bool merge_quadrics = true;
  float merge_quadric_rms_mm = 0.4f;      // Sampson distance; a cylinder root may become a quadric
  float min_quadric_rank_margin = 0.02f;  // below: a pair of planes (algo/fit_quadric.h), not merged
  // Full-resolution labelling: distance to the region's surface up to max(this, 3 x its rms).
  float label_max_distance_mm = 0.5f;
};

Status ValidateSegmentationConfig(const SegmentationConfig& config);

struct Segment {
  enum class Surface { kPlane, kCylinder, kQuadric, kCurved };  // kCurved: none of them fits
  int label = 0;                                                // 1-based, its value in labels()
  int pixels = 0;                                               // labelled pixels of the full grid
  int cells = 0;                                                // decimated cells
  int patches = 0;                                              // grown patches merged into it
  Surface surface = Surface::kCurved;
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ(), centroid_mm = Eigen::Vector3d::Zero();  // of its cells
  double plane_rms_mm = 0;
  Eigen::Vector3d axis_dir = Eigen::Vector3d::UnitZ(), axis_point_mm = Eigen::Vector3d::Zero();  // kCylinder
  double radius_mm = 0, cylinder_rms_mm = 0;
  double quadric[10] = {};  // kQuadric: unit coefficients (algo/fit_quadric.h)
  double quadric_rms_mm = 0;
  int x0 = 0, y0 = 0, x1 = -1, y1 = -1;  // bounding box of its pixels, inclusive
};

struct SegmentationStats {
  int cells = 0, cells_with_normal = 0, seeds = 0;
  int patches = 0, dropped_small = 0;
  int plane_merges = 0, cylinder_trials = 0, cylinder_merges = 0, quadric_trials = 0, quadric_merges = 0;
  int regions = 0, dropped_over_capacity = 0;
  int labelled_pixels = 0;
  bool patch_capacity_reached = false, adjacency_capacity_reached = false;
};

class Segmenter {
 public:
  Segmenter();
  ~Segmenter();
  Status Configure(int width, int height, const SegmentationConfig& config);
  Status Run(const PointGrid& grid, SegmentationStats* stats = nullptr);

  // width x height, 0 = no region, else 1..region_count().
  ImageView<const std::int32_t> labels() const;
  int region_count() const { return regions_; }
  const Segment& region(int i) const;  // i in [0, region_count()), label i + 1
  // Unit normal of the decimated cell nearest pixel (x, y), any sign; false where it has none.
  bool Normal(int x, int y, Eigen::Vector3f* normal) const;
  const SegmentationConfig& config() const { return config_; }

 private:
  struct Patch;
  struct Pair;
  void LocalPlanes(const PointGrid& grid);
  void Grow(SegmentationStats* st);
  void Adjacency(SegmentationStats* st);
  int Find(int p);
  void Unite(int a, int b);
  void MergePlanes(SegmentationStats* st);
  void MergeCylinders(SegmentationStats* st);
  void MergeQuadrics(SegmentationStats* st);
  double MergeTolerance(int ra, int rb, double cap) const;
  double PartTolerance(int r, double cap) const;
  bool PartsFit(int ka, int kb, double threshold, double tol_a, double tol_b, bool quadric, const CylinderFit* cyl,
                const QuadricFit* quad) const;
  int Gather(int root, int stride, int offset);
  void Finish(SegmentationStats* st);
  void LabelPixels(const PointGrid& grid, SegmentationStats* st);
  Eigen::Vector3f CellPoint(int cell) const;

  SegmentationConfig config_;
  int width_ = 0, height_ = 0, gw_ = 0, gh_ = 0, patches_ = 0, pairs_ = 0, regions_ = 0;
  std::unique_ptr<float[]> cell_xyz_, normal_, rms_;  // per cell: point, normal (3 floats, NaN: none), rms
  std::unique_ptr<std::int32_t[]> cell_label_, queue_, next_, order_;  // per cell
  std::unique_ptr<std::uint8_t[]> tried_;                              // per cell
  std::unique_ptr<std::int32_t[]> label_, pixel_queue_;                // per pixel
  std::unique_ptr<Patch[]> patch_;                                     // limits::kMaxGrownPatches + 1
  std::unique_ptr<Pair[]> pair_, hash_;                                // adjacency list and its hash table
  std::unique_ptr<int[]> rank_, final_label_;                          // per patch
  std::unique_ptr<Segment[]> region_;                                  // limits::kMaxRegions
  std::unique_ptr<Eigen::Vector3d[]> fit_points_, fit_normals_;
};

}  // namespace seamhead
