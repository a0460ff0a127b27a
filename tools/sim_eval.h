// Ground-truth evaluation of a simulated scan (host): the depth error of
// every rectified left pixel against the simulator's exact geometry.
#pragma once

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

}  // namespace seamhead::tools
