// Lap joint (one plate lying on another): no dark gap; the seam is the corner where the upper plate's
// edge face meets the lower plate, found from the step between the two fitted planes
// (algo/primitives.h, normals toward the viewpoint) and the segmentation's labels on the organized
// point grid (algo/point_grid.h, algo/segmentation.h).
// 1. the pair: the normals within max_parallel_deg, the upper plane (nearer the viewpoint: larger
//    offset along the normals) min_step_mm..max_step_mm above the lower one (IsLapPair);
// 2. touch: from every pixel of the upper region whose neighbour along a row or column is not upper,
//    a walk outward along that row or column reaches a pixel of the lower region across at most
//    touch_px pixels without a point (or with one on neither plate) and max_face_px pixels whose point
//    lies between the plates (the edge face, unlabelled or a small region of its own). Each such pixel
//    and direction gives an edge point: the region's edge lies between the pixel and its outward
//    neighbour, so the point is the pixel's, half a pixel step outward (the step measured toward the
//    inner neighbour), on the upper plane: unbiased for any edge direction. The walk's points at least
//    face_margin_mm (at most 0.3 of the step: clear of the creases the matcher rounds) from both plates
//    are face points;
// 3. lines: sequential RANSAC in the upper plane (deterministic seed; up to max_edges lines of at least
//    min_edge_points edge points within outlier_mm, a rectangular plate has four; a line parallel to one
//    found and within 3 outlier_mm of it is a fringe, not an edge), then least squares with trimmed
//    refits (threshold max(3 rms, 0.05 mm), at most outlier_mm): the top edge. Optionally
//    (follow_window_mm > 0) the top edge follows the boundary's slow bends (a smooth curve): at each
//    sample the slope of the edge points' offsets from the line by local linear regression over twice
//    the window, the offset by their mean over the window with that slope (tricube weights, one robust
//    refit each; at the ends of a piece the windows are one-sided and the curve less certain);
// 4. down to the corner, in the cross-section across the edge (outward m in the upper plane, normal n):
//    * edge face seen (with a viewpoint: the square face's normal m turned toward it; without one: most
//      walks crossed face points): the corner is where the face, seen at most max_face_incidence_deg
//      from its normal, meets the lower plane: square to the plates at the trimmed mean of its points'
//      u (square_edge), else along their trimmed least-squares line u(v); at least min_face_points over
//      a quarter of the step, the line within max_face_angle_deg of n (its angle is reported: crease
//      rounding by the matcher tilts it, which is why a square face is the default). It does not depend
//      on where the segmentation put the region boundary; the boundary's offset from the face's top is
//      reported (LapEdgeStats::boundary_offset_mm);
//    * otherwise (the face turned away: the top edge occludes the corner, a depth step in the image; or
//      a face too narrow or grazing to fit: a crease): the boundary is taken back to the top edge by its
//      bias (boundary_bias_*, crease_bias_px; see LapConfig) times the pixel footprint across the edge (the
//      derivative of the grid's points along the boundary's image normal, 2 px inside; fitted as a
//      straight line along the edge, since it changes with depth), then down along n to the lower plane
//      (a square cut);
// 5. pieces: edges meeting at a corner of the upper plate (their top edges cross within max_gap_mm of
//    both extents) end there; the edge points' extent along the line, split where they leave a gap over
//    max_gap_mm, pieces shorter than min_piece_mm dropped, sampled every spacing_mm along the corner with
//    unit tangents oriented so that the upper plate lies on the left (n x tangent points into it).
// Labels alone place a boundary that runs along the pixel grid for long to +-half a pixel only.
// Robot frame, mm; px. Configure() allocates every buffer; Find() allocates nothing.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <memory>
#include <span>

#include "algo/core/image.h"
#include "algo/core/status.h"
#include "algo/point_grid.h"
#include "algo/primitives.h"
#include "algo/seam_intersect.h"
#include "algo/seam_types.h"

namespace seamhead {

inline constexpr int kMaxLapEdges = 8;  // lines (edges of the upper plate) of one lap pair

struct LapConfig {
  double max_parallel_deg = 5;               // the plates' normals within this, (0, 30]
  double min_step_mm = 2, max_step_mm = 30;  // upper above lower, 0 < min < max <= 1000
  int touch_px = 6;          // pixels without a point (or off both plates) a walk crosses, [1, 64]
  int max_face_px = 48;      // face pixels a walk may cross in addition, [0, 512]
  double spacing_mm = 1;     // along the corner, [0.01, 100]
  double outlier_mm = 1.5;   // line and face inliers, (0, 50]
  int min_edge_points = 30;  // a line needs this many, [3, max_edge_points]
  // Where the upper region's boundary lies from the plate's top edge, along the boundary's image normal,
  // px: > 0 outward (the matcher fattens the foreground), < 0 inward (pixels near the edge are lost).
  // At an occluding step: boundary_bias_row_px for a boundary crossing the rows (the depth step along the
  // epipolar lines), boundary_bias_col_px for one along them, in between by the squared components of
  // the image normal, scaled by the step: 0 up to bias_zero_step_mm, in full from bias_full_step_mm,
  // linear between (the matcher loses more pixels at a larger disparity jump, up to its window radius).
  // At a crease beside a seen face that is not fitted: crease_bias_px. [-16, 16] px; 0 <= zero < full.
  // The defaults are what the simulated head (config/rig.yaml, config/scan.yaml: 5x5 window, about 600 mm
  // away) shows on plates 3, 6 and 10 mm thick (config/scenes/plate_table.yaml and two variants).
  double boundary_bias_row_px = -2.1, boundary_bias_col_px = -0.6;
  double bias_zero_step_mm = 2, bias_full_step_mm = 7;
  double crease_bias_px = -0.85;
  bool square_edge = true;             // the edge face square to the plates (else its fitted slope is used)
  double face_margin_mm = 2.5;         // face points this far from both plates (<= 0.3 step), [0, 10]
  int min_face_points = 40;            // a face fit needs this many, [3, max_face_points]
  double max_face_angle_deg = 45;      // face vs the plate normal (0: square cut), (0, 80]
  double max_face_incidence_deg = 88;  // face normal vs the viewing ray, (0, 90)
  double max_gap_mm = 5;               // edge points farther apart along the line split it, (0, 1e4]
  double min_piece_mm = 5;             // shorter pieces are dropped, [0, 1e4]
  int max_edges = 4;                   // [1, kMaxLapEdges]
  int ransac_iterations = 256;         // [1, 100000]
  double follow_window_mm = 0;         // 0: straight lines; else the local regression window, [0, 1e4]
  int max_edge_points = 16384;         // capacities, [16, 1 << 22]
  int max_face_points = 32768;
};

Status ValidateLapConfig(const LapConfig& config);

// Angle and step of two planes (kPlane primitives; else planes = false). step_mm > 0: b lies above a
// (farther along the mean of the normals, i.e. nearer the viewpoint the normals face).
struct PlanePairGeometry {
  bool planes = false;
  double angle_deg = 90;  // between the normals, [0, 180]
  double step_mm = 0;     // signed offset of b from a along the mean normal
};
PlanePairGeometry MeasurePlanePair(const Primitive& a, const Primitive& b);

// A lap pair: two planes within max_parallel_deg whose step is within [min_step_mm, max_step_mm].
// *a_is_upper (optional) tells which lies above. Geometry only: whether they touch in the image is
// Find()'s business (it returns no curve when they do not).
bool IsLapPair(const Primitive& a, const Primitive& b, const LapConfig& config, bool* a_is_upper = nullptr);
// The same for primitives[a], primitives[b]; *upper, *lower (optional) get the indices.
bool IsLapPair(std::span<const Primitive> primitives, int a, int b, const LapConfig& config,
               int* upper = nullptr, int* lower = nullptr);

struct LapEdgeStats {
  int edge_points = 0;     // edge points within outlier_mm of the line
  int inliers = 0;         // after the trimmed refits
  double rms_mm = 0;       // inliers to the top-edge line, in the upper plane
  int pieces = 0;          // emitted
  double length_mm = 0;    // emitted, along the corner
  bool occluding = false;  // the face turned away from the viewpoint: a depth step at the top edge
  bool face_fit = false;   // the corner from the fitted edge face
  int face_points = 0;     // candidates of this line; face_inliers of them used by the face's estimate
  int face_inliers = 0;
  double face_rms_mm = 0;
  double face_angle_deg = 0;      // fitted face vs the plate normal, signed: > 0 leans outward at the bottom
  double boundary_offset_mm = 0;  // face fit: region boundary minus the face's top edge, outward > 0
  double footprint_mm = 0;        // one pixel across the edge (image normal) on the upper plate
  double bias_mm = 0;      // the boundary's shift (outward > 0) taken off (boundary_bias_*_px x footprint)
  Line3 top_edge, corner;  // fitted lines; corner.direction is the samples' orientation
  Eigen::Vector3d outward = Eigen::Vector3d::Zero();  // unit, in the upper plane, toward the lower plate
};

struct LapStats {
  double angle_deg = 0, step_mm = 0;  // of the pair
  int boundary_points = 0;            // edge points (upper boundary pixel and walk direction) touching lower
  int face_candidates = 0;            // face points found
  bool edge_capacity_reached = false, face_capacity_reached = false;
  int edges = 0;  // lines found (each with its pieces in the curve)
  LapEdgeStats edge[kMaxLapEdges];
};

class LapSeamFinder {
 public:
  LapSeamFinder();
  ~LapSeamFinder();
  // Buffers for width x height grids and label images.
  Status Configure(int width, int height, const LapConfig& config);
  // Plane normals face this point (the camera centre, robot frame, mm); it decides whether an edge face
  // is seen (and may be fitted) or turned away (a depth step). Without one the walks vote.
  void SetViewpoint(const Eigen::Vector3d& viewpoint_mm);
  void ClearViewpoint() { has_viewpoint_ = false; }

  // The lap seam between primitives[upper] and primitives[lower] (indices; their `region` is their
  // label). kFailedPrecondition before Configure(); kInvalidArgument: a grid or labels of another size, an
  // index out of range, not two planes, not a lap pair (IsLapPair with upper above lower), an unconfigured
  // output curve; kResourceExhausted: more pieces or samples than the curve holds. No edge found (the
  // regions do not touch, too few edge points) is not an error: the curve has no pieces.
  Status Find(const PointGrid& grid, ImageView<const std::int32_t> labels,
              std::span<const Primitive> primitives, int upper, int lower, IntersectionCurve* out,
              LapStats* stats = nullptr);

  const LapConfig& config() const { return config_; }

 private:
  struct EdgePoint;
  struct FacePoint;
  struct Sorted {
    double s, u;  // along the line, outward from it (mm)
  };
  struct Frame;
  void Collect(const PointGrid& grid, ImageView<const std::int32_t> labels, const Frame& f, LapStats* st);
  struct LineModel;
  // Steps 3 (the inliers of line `line`), 4, and the extent; its inliers go to sorted_[first, ...).
  void Model(const PointGrid& grid, ImageView<const std::int32_t> labels, const Frame& f, int line,
             const Eigen::Vector2d& centre, const Eigen::Vector2d& direction, double threshold, int first,
             LineModel* lm, LapEdgeStats* es);
  // Step 5.
  Status Emit(const LineModel& lm, LapEdgeStats* es, IntersectionCurve* out);

  LapConfig config_;
  int width_ = 0, height_ = 0;
  bool has_viewpoint_ = false;
  Eigen::Vector3d viewpoint_mm_ = Eigen::Vector3d::Zero();
  int edges_ = 0, faces_ = 0;
  std::unique_ptr<EdgePoint[]> edge_;
  std::unique_ptr<FacePoint[]> face_;
  std::unique_ptr<int[]> remaining_, walk_;
  std::unique_ptr<Sorted[]> sorted_;
  std::unique_ptr<LineModel[]> lines_;    // kMaxLapEdges
  std::unique_ptr<std::uint8_t[]> mark_;  // per pixel: bits 0-3 edge point per direction, 4 face point
};

}  // namespace seamhead
