// Composition root of the simulated head: a SimHead behind the HAL and the
// scan engine on top, configured from rig, scene and scan configuration.
#pragma once

#include <memory>
#include <string>

#include "firmware/config_files.h"
#include "firmware/scan_engine.h"
#include "firmware/thread_pool.h"
#include "hal/sim/sim_head.h"

namespace seamhead::fw {

struct DepthReport {
  double mean_abs_mm = 0, mean_signed_mm = 0, rms_mm = 0, p95_mm = 0, max_abs_mm = 0;
  double valid_fraction = 0, bad_1mm_fraction = 0;
  int truth_pixels = 0;    // rectified left pixels that see lit surface in both cameras
  int matched_pixels = 0;  // of those, pixels with a disparity
  int outside_truth = 0;   // disparities where the truth says nothing is seen by both
};

class SimSystem {
 public:
  // `calib` defaults to the rig's true calibration when null.
  Status Configure(const sim::RigConfig& rig, const sim::Scene& scene, const ScanConfig& config,
                   const StereoCalibration* calib = nullptr);
  ScanEngine& engine() { return engine_; }
  sim::SimHead& head() { return *head_; }
  const ScanConfig& config() const { return config_; }
  // Depth error of the engine's last scan against the simulator's truth.
  // error_map (optional): signed depth error per rectified left pixel, mm, NaN where none.
  DepthReport Evaluate(Image<float>* error_map = nullptr) const;

 private:
  std::unique_ptr<sim::SimHead> head_ = std::make_unique<sim::SimHead>();
  ThreadPool pool_;  // workers for rectification and matching, started once
  ScanEngine engine_;
  ScanConfig config_;
};

std::string DepthReportJson(const DepthReport& r);

}  // namespace seamhead::fw
