// One simulated scan matched twice — by seamhead and by the test oracle
// (zncc_oracle.h) on the same raw frames — and both disparity images
// evaluated per true surface (tools/accuracy.h). Used by the accuracy tests
// and by the program that writes docs/accuracy.md.
#pragma once

#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "algo/core/status.h"
#include "firmware/engine/scan_config.h"
#include "hal/sim/rig.h"
#include "hal/sim/scene.h"
#include "tools/accuracy.h"

namespace seamhead::test {

struct AccuracyRun {
  tools::SurfaceTruth truth;
  Image<float> ours, oracle;                // disparity, rectified left
  Image<std::uint8_t> rejections;           // seamhead's Rejection per pixel
  tools::SurfaceReport ours_all, oracle_all;  // every valid pixel of each
  tools::SurfaceReport ours_common, oracle_common;  // the pixels both keep
  fw::ScanReport scan;
  std::vector<cv::Mat> rectified[2];  // seamhead's rectified pattern frames (with keep_rectified)
  double oracle_ms = 0;
};

// The scan configuration of the matcher figures: smoothing off, no mesh,
// workpiece or seams (they do not change the disparity), raw frames kept.
fw::ScanConfig MatcherFiguresConfig(fw::ScanConfig config);

// Configures a simulated head, scans once, runs the oracle on the raw pattern frames.
Result<AccuracyRun> RunAccuracy(const sim::RigConfig& rig, const sim::Scene& scene, const fw::ScanConfig& config,
                                bool keep_rectified = false);

}  // namespace seamhead::test
