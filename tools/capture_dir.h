// Replayable capture directories (docs/capture-format.md): calib.yaml,
// capture.yaml and the raw frames as PNG. Host side; they may allocate.
#pragma once

#include <string>

#include "algo/core/status.h"
#include "firmware/engine/scan_engine.h"
#include "hal/replay/replay_head.h"
#include "tools/calibration_files.h"

namespace seamhead::tools {

// Writes calib.yaml, capture.yaml and frame PNGs of the engine's last scan.
// The engine must have been configured with keep_raw_frames.
Status SaveCapture(const std::string& dir, const fw::ScanEngine& engine, double near_mm, double far_mm);

// Reads every PNG named in the manifest into the replay head, checking size.
Status LoadCaptureImages(const std::string& dir, const CaptureManifest& manifest, int width, int height,
                         replay::ReplayHead* head);

}  // namespace seamhead::tools
