// Files the head reads and writes at start-up: rig (simulated head), scene,
// scan configuration, calibration (OpenCV FileStorage YAML) and capture
// manifests. Formats: docs/capture-format.md, docs/config.md.
#pragma once

#include <string>
#include <vector>

#include "algo/calibration.h"
#include "firmware/scan_engine.h"
#include "hal/sim/rig.h"
#include "hal/sim/scene.h"

namespace seamhead::fw {

Result<sim::RigConfig> LoadRig(const std::string& path);
Result<sim::Scene> LoadScene(const std::string& path);
Result<ScanConfig> LoadScanConfig(const std::string& path);

// The calibration a perfect calibration of the simulated rig would give.
StereoCalibration TrueCalibration(const sim::RigConfig& rig);

Result<StereoCalibration> LoadCalibration(const std::string& path);
// Writes calib.yaml readable by cv::FileStorage and by LoadCalibration;
// adds R1 R2 P1 P2 Q when `rect` is given.
Status SaveCalibration(const std::string& path, const StereoCalibration& calib, const Rectification* rect);

struct CaptureFrame {
  std::string left, right;  // PNG file names relative to the capture directory
  hal::Illumination role = hal::Illumination::kPattern;
};

struct CaptureManifest {
  std::vector<CaptureFrame> frames;
  bool has_working_range = false;
  double near_mm = 0, far_mm = 0;
};

Result<CaptureManifest> LoadCaptureManifest(const std::string& path);
Status SaveCaptureManifest(const std::string& path, const CaptureManifest& manifest);

}  // namespace seamhead::fw
