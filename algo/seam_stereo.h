// Stereo seam: the 2-D seam pieces of the rectified left and right images (algo/seam_features.h)
// matched along rectified rows (the epipolar constraint: a seam sample of left row y lies on right row
// y), disparity d = x_left - x_right per row from the splines' subpixel centres and edges;
// triangulation X = robot_from_rect * Q * [x y d 1]^T (as algo/triangulate.h) of the centre and both
// edges, the tangent by central differences over +-2 rows, the gap width across it; and a check against the
// dense surface (a PointGrid on the left rectified grid): on each side of the gap a line fitted to the row's
// surface points (least squares in x, one refit without outliers) is extrapolated to the gap edge, and a seam
// point farther than tolerance_mm from the segment joining the two is rejected and counted.
// Robot frame, mm; px. Containers are sized in Configure(); the calls allocate nothing.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <memory>
#include <span>

#include "algo/core/fixed_vector.h"
#include "algo/core/status.h"
#include "algo/point_grid.h"
#include "algo/seam_features.h"
#include "algo/seam_types.h"
#include "config/limits.h"

namespace seamhead {

struct SeamStereoConfig {
  double min_disparity = 1;      // px, x_left - x_right
  double max_disparity = 1000;   // px
  int min_overlap_rows = 10;     // rows a left and a right piece must share with consistent disparity
  double max_width_ratio = 1.6;  // widths (px) of a matched row may differ by this factor (plus 1 px)
};

Status ValidateSeamStereoConfig(const SeamStereoConfig& config);

struct SeamMatch {
  float y = 0;                                  // rectified row
  float left_x = 0, centre_x = 0, right_x = 0;  // left image, px
  float d_left = 0, d_centre = 0, d_right = 0;  // disparities of the left edge, centre, right edge, px
  float quality = 0;                            // min of the two samples' qualities
};

struct SeamPoint3D {
  enum class Surface : std::uint8_t { kUnchecked, kOnSurface, kOffSurface, kNoSurface };
  Eigen::Vector3d position_mm = Eigen::Vector3d::Zero();                                  // gap centre
  Eigen::Vector3d left_mm = Eigen::Vector3d::Zero(), right_mm = Eigen::Vector3d::Zero();  // gap edges
  Eigen::Vector3d tangent = Eigen::Vector3d::UnitX();  // unit, along increasing rows
  double gap_mm = 0;                                   // edge to edge across the tangent
  double surface_dist_mm = 0;     // distance to the bridged surface (after CheckSeamAgainstSurface)
  // The surface on each side extrapolated to the gap edge (kOnSurface / kOffSurface points only).
  Eigen::Vector3d surface_left_mm = Eigen::Vector3d::Zero(), surface_right_mm = Eigen::Vector3d::Zero();
  float row = 0;                  // rectified left row
  float left_x = 0, right_x = 0;  // gap edges in the left image, px
  float quality = 0;
  Surface surface = Surface::kUnchecked;
};

using SeamMatches = SeamPieceList<SeamMatch>;
using SeamPoints3D = SeamPieceList<SeamPoint3D>;

struct SeamMatchStats {
  int matched_pieces = 0;    // left pieces with a right partner
  int unmatched_pieces = 0;  // left pieces without one
  int rows = 0;              // matched rows written
  int rows_rejected = 0;     // shared rows with a disparity outside the range or unlike widths
  int overflow = 0;          // rows that did not fit the output
};

// Matches every left piece with the right piece that shares the most rows with a disparity in range and a
// similar width; one output piece per matched left piece (its shared rows, in row order). kResourceExhausted
// is not raised: rows beyond the output's capacity are counted in stats.overflow.
Status MatchSeamPieces(const SeamPieces2D& left, const SeamPieces2D& right, const SeamStereoConfig& config,
                       SeamMatches* out, SeamMatchStats* stats = nullptr);

// Triangulates the matches into `out` (same pieces). Rows whose reprojection is singular or behind the
// camera (w <= 0) are skipped and counted in *skipped. kInvalidArgument for a non-finite Q or transform.
Status TriangulateSeam(const SeamMatches& matches, const Eigen::Matrix4d& Q,
                       const Eigen::Matrix4d& robot_from_rect, SeamPoints3D* out, int* skipped = nullptr);

struct SeamSurfaceConfig {
  double tolerance_mm = 0.5;  // farther from the bridged surface: rejected
  int offset_px = 2;          // surface samples start this far outside each gap edge
  int band_px = 12;           // and span this many pixels, [3, 200]
  int min_points = 4;         // valid surface points needed on each side
  bool remove_rejected = true;
};

struct SeamSurfaceStats {
  int checked = 0, on_surface = 0, rejected = 0, no_surface = 0;
};

// Checks every point of `points` (from TriangulateSeam: row and gap edges on the left image) against `grid`
// (the same rectified left image grid, robot frame); marks SeamPoint3D::surface and surface_dist_mm;
// removes the rejected points when config.remove_rejected. Points without enough surface on a side are
// kept (kNoSurface).
Status CheckSeamAgainstSurface(const PointGrid& grid, const SeamSurfaceConfig& config, SeamPoints3D* points,
                               SeamSurfaceStats* stats = nullptr);

}  // namespace seamhead
