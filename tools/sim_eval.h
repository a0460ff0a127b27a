// Ground-truth evaluation of a simulated scan (host): the depth error of
// every rectified left pixel against the simulator's exact geometry, the
// workpiece model against the true surfaces, measured weld seams against the
// scene's true seams.
#pragma once

#include <Eigen/Core>
#include <vector>

#include "algo/seam_path.h"
#include "firmware/result/result_json.h"
#include "firmware/targets/sim/sim_target.h"

namespace seamhead::tools {

struct DepthReport {
  double mean_abs_mm = 0, mean_signed_mm = 0, rms_mm = 0, p95_mm = 0, max_abs_mm = 0;
  double valid_fraction = 0, bad_1mm_fraction = 0;
  int truth_pixels = 0;    // rectified left pixels that see lit surface in both cameras
  int matched_pixels = 0;  // of those, pixels with a disparity
  int outside_truth = 0;   // disparities where the truth says nothing is seen by both
};

// Depth error of the target's last scan. error_map (optional): signed depth
// error per rectified left pixel, mm, NaN where none.
DepthReport EvaluateDepth(const fw::SimTarget& target, Image<float>* error_map = nullptr);
fw::Json DepthReportJson(const DepthReport& report);

// The workpiece model of the target's last scan against the scene's true
// surfaces (docs/result.md, "report.json"): one object per true surface seen
// by at least `min_pixels` truth pixels (sampled every `stride` px), matched
// to the fitted primitive whose region covers most of it, with fit_rms_mm,
// normal_error_deg (planes), edge_length_error_mm (a rectangular face fully
// in view), radius_error_mm / axis_error_deg / length_error_mm (cylinders);
// and per box its vertices whose three planes (a hidden bottom face replaced
// by the plane it stands on) were all fitted: vertex_error_mm, the distance of
// the three fitted planes' intersection to the true vertex.
struct PrimitiveReport {
  fw::Json surfaces = fw::Json::array();
  fw::Json vertices = fw::Json::array();
};
PrimitiveReport EvaluatePrimitives(const fw::SimTarget& target, int stride = 2, int min_pixels = 1500);

// A true seam of the scene (sim::SeamTruth) sampled every `step` mm along its
// curve (robot frame): gap_of: the gap's centre curve on the surface (plane:
// over its whole y extent; cylinder: the closed ring); line: the segment;
// intersection: the intersection curve of the two cylinders, found per angle
// around the thinner one (smaller radius) as the root of a quadratic along its
// axis within its length (the root farther along its +z when both are), so
// for a branch ending inside a header it is the closed saddle curve; angles
// without a root break the curve. A sample is visible when it lies inside the
// left image, the left camera's ray hits within 1 mm of it, and that surface
// point is lit by the projector and seen unoccluded by the right camera (a
// gap's edges: both cameras at most kSeamMaxIncidenceDeg from the normal); for
// a gap, both its edges (0.3 mm outside the gap, across the curve in the
// surface) must be so, the centre itself lies in the gap.
struct TrueSeamCurve {
  sim::SeamTruth truth;
  struct Sample {
    Eigen::Vector3d position_mm = Eigen::Vector3d::Zero();
    Eigen::Vector3d tangent = Eigen::Vector3d::UnitX();  // unit, along the curve
    double width_mm = SeamPathPoint::kNotMeasured;       // gap width (gap_of), else NaN
    bool visible = false;
    bool link = false;  // a segment joins it to the next sample (closed: the last to the first)
  };
  std::vector<Sample> samples;
  double step_mm = 0;    // sample spacing along the curve
  double length_mm = 0;  // of the whole curve
};
// Samples of the scene's true seam `index`; visibility when `head` is given
// (its scene is the one sampled).
TrueSeamCurve SampleTrueSeam(const sim::Scene& scene, int index, double step_mm = 0.25,
                             const sim::SimHead* head = nullptr);

// Measured weld seams (algo/seam_path.h, robot frame, mm) against the true
// seams of the head's scene (config/scenes/*.yaml `seams:`). A measured path
// point belongs to the nearest true seam if it is within kSeamAssignMm of its
// curve (point to polyline); measured seams with no point so assigned are
// false seams. `seams`: one object per TRUE seam in the scene's order (an
// empty array for a scene without true seams):
//   index, type, source ("gap_of", "line", "intersection"), true_length_mm,
//   visible_length_mm (of the curve's segments with both ends visible);
//   points (assigned path points), mean_dist_mm, max_dist_mm (their distance
//   to the true curve);
//   coverage: the fraction of the visible samples within kSeamCoverMm of a
//   segment between consecutive assigned path points of one measured seam
//   (null when nothing is visible); tangent_error_deg {mean, p95}: angle
//   between measured and true tangent at the nearest curve point, sign-agnostic;
//   gap_error_mm {mean, p95, points} (gap_of seams, over points with a finite
//   gap_mm): |gap_mm - true width at the nearest curve point|;
//   pieces (measured seams with points assigned here) and per_piece [{seam
//   (index in the SeamSet), type (measured), points, coverage, mean_dist_mm}];
//   bridged_points: assigned points whose nearest true sample is farther than
//   kSeamBridgeMm from every visible sample (a path bridged across a shadow
//   or occlusion). Statistics without points are null.
inline constexpr double kSeamAssignMm = 10.0, kSeamCoverMm = 1.5, kSeamBridgeMm = 2.0;
inline constexpr double kSeamMaxIncidenceDeg = 75.0;  // visible: seen by both cameras at most this from the normal
struct SeamReport {
  fw::Json seams = fw::Json::array();
  int measured_seams = 0;     // seams in the SeamSet
  int false_seams = 0;        // measured seams with no point within kSeamAssignMm of a true seam
  int unassigned_points = 0;  // measured path points farther than that from every true seam
};
SeamReport EvaluateSeams(const sim::SimHead& head, const SeamSet& seams);
inline SeamReport EvaluateSeams(const fw::SimTarget& target, const SeamSet& seams) {
  return EvaluateSeams(target.head(), seams);
}
// {"true_seams": seams, "measured_seams", "false_seams", "unassigned_points"}.
fw::Json SeamReportJson(const SeamReport& report);

}  // namespace seamhead::tools
