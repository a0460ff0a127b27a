// Host-side files: writing calib.yaml (with R1 R2 P1 P2 Q for other tools)
// and the manifest of a replayable capture directory (capture.yaml).
// Formats: docs/capture-format.md.
#pragma once

#include <string>
#include <vector>

#include "algo/calibration.h"
#include "algo/core/status.h"
#include "hal/projector.h"

namespace seamhead::tools {

// Writes calib.yaml readable by cv::FileStorage and by fw::LoadCalibration;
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

}  // namespace seamhead::tools
