// Files the head reads at start-up: the scan configuration (scan.yaml) and
// the calibration (calib.yaml, OpenCV FileStorage YAML). Formats:
// docs/config.md, docs/capture-format.md. Start-up only (allocates).
#pragma once

#include <string>

#include "algo/calibration.h"
#include "firmware/config/yaml_reader.h"
#include "firmware/engine/scan_config.h"

namespace seamhead::fw {

Result<ScanConfig> LoadScanConfig(const std::string& path);
// Reads the keys of a scan configuration from `root` (a file's root or a
// mapping inside another file, e.g. the head configuration's `scan:`).
Result<ScanConfig> ReadScanConfig(const YamlNode& root, const std::string& file);

Result<StereoCalibration> LoadCalibration(const std::string& path);

}  // namespace seamhead::fw
