// Host-side outputs of a scan: binary PLY cloud, 16-bit disparity PNG,
// result.json, and saving / loading a replayable capture directory.
// These run after the scan, on the host; they may allocate.
#pragma once

#include <string>

#include "algo/core/status.h"
#include "firmware/config_files.h"
#include "firmware/scan_engine.h"
#include "hal/replay/replay_head.h"

namespace seamhead::fw {

// Binary little-endian PLY: float x y z (mm, robot frame) and uchar intensity.
Status WritePly(const std::string& path, const PointBuffer& points);

// 16-bit PNG, value = round(16 * (d - offset_px)), 0 = no disparity.
// offset_px is 0 when every disparity of the search range is >= 1 px (then
// the file is exactly OpenCV's CV_16S x16 convention), else min_disparity - 1.
int DisparityPngOffset(const SssdConfig& matcher);
Status WriteDisparityPng(const std::string& path, ImageView<const float> disparity, int offset_px);

struct ResultExtras {
  std::string source;  // "sim:<scene>" or "replay:<dir>"
  std::string report;  // optional extra JSON object members, already formatted
};
Status WriteResultJson(const std::string& path, const ScanReport& r, const ScanEngine& engine,
                       const ResultExtras& extras);

// Writes calib.yaml, capture.yaml and frame PNGs of the engine's last scan.
Status SaveCapture(const std::string& dir, const ScanEngine& engine, double near_mm, double far_mm);

// Reads every PNG named in the manifest into the replay head, checking size.
Status LoadCaptureImages(const std::string& dir, const CaptureManifest& manifest, int width, int height,
                         replay::ReplayHead* head);

Status MakeDirectory(const std::string& dir);

// A picture of a signed error map (mm): blue = too near, red = too far,
// saturating at +-full_scale_mm; black where there is no value.
Status WriteErrorMap(const std::string& path, ImageView<const float> error_mm, double full_scale_mm);
// Raw little-endian float32 dump (width, height as int32 header) for analysis.
Status WriteFloatImage(const std::string& path, ImageView<const float> img);

}  // namespace seamhead::fw
