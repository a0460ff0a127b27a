// Settings of one scan: patterns, capture timing, matcher, working range,
// filters. Read from scan.yaml (docs/config.md) by firmware/config.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <memory>
#include <string>

#include "algo/diffusion.h"
#include "algo/mesh.h"
#include "algo/patterns.h"
#include "algo/seam_extract.h"
#include "algo/seam_offset.h"
#include "algo/sssd.h"
#include "algo/triangulate.h"
#include "algo/workpiece_model.h"

namespace seamhead::fw {

// A job's taught seam and fit-up tolerances: each scan reports the measured seam's offset from the taught
// one and whether gap and mismatch are within the tolerances.
struct FitUpConfig {
  int taught_points = 0;  // 0: no taught seam
  std::shared_ptr<const Eigen::Vector3d[]> taught_mm;  // ordered along the seam, robot frame (read once)
  std::string taught_file;                             // where it came from, for messages
  double max_gap_mm = 3, min_gap_mm = 0;               // every measured gap within [min, max]
  double max_mismatch_mm = 1;                          // |mismatch| at most this
  double max_deviation_mm = 1;  // after the rigid correction, no path point farther from the taught seam
  SeamOffsetConfig offset;
};

struct ScanConfig {
  PatternConfig patterns;
  bool capture_uniform = true;
  bool capture_dark = true;
  int frame_timeout_ms = 200;         // per frame: projector ready + exposure + delivery
  std::uint32_t trigger_pulse_us = 100;  // camera trigger pulse width
  SssdConfig matcher;                  // disparity range is set from the working range
  double near_mm = 520, far_mm = 700;  // working range, depth along the rectified axis
  double rectify_alpha = 0.0;          // 0: only valid pixels, 1: all source pixels (Bouguet)
  int speckle_min_region_px = 64;      // disparity regions smaller than this are removed (0: off)
  double speckle_max_step_px = 1.0;    // neighbours closer than this belong to one region
  DiffusionConfig smoothing;           // edge-preserving (Perona–Malik) smoothing of the disparity
  bool mesh_enabled = true;            // triangle mesh of the point grid (mesh.ply)
  MeshConfig mesh;
  bool workpiece_enabled = true;       // segmentation into surfaces and primitive fits
  WorkpieceConfig workpiece;
  bool seams_enabled = true;           // weld seams (needs capture_uniform; gapless seams need the workpiece)
  SeamExtractConfig seams;
  FitUpConfig fit_up;                  // the job's taught seam and tolerances
  // Host option (not in scan.yaml): also keep every raw frame, for saving a
  // replayable capture. The head keeps only rectified frames.
  bool keep_raw_frames = false;
};

struct StageTimes {
  double capture = 0;      // waiting for projector and cameras (rectification overlaps it)
  double rectify = 0;      // rectifying the pairs as they arrive
  double match = 0, filter = 0, smooth = 0, triangulate = 0, mesh = 0, segment = 0, fit = 0;
  double seam_detect = 0, seam_match = 0, seam_path = 0;  // seam features, stereo seam points, curves
  double total = 0;        // ms
};

// The fit-up check of a job with a taught seam (see FitUpConfig).
struct FitUpReport {
  bool checked = false;     // a taught seam was configured and a measured seam of the same type found
  int seam = -1;            // the measured seam compared (index in the scan's seams)
  SeamOffset offset;        // measured = offset.transform * taught
  double gap_min_mm = 0, gap_max_mm = 0, mismatch_max_mm = 0;  // over the compared seam's path points
  bool go = false;          // gap, mismatch and offset within the job's tolerances
  char reason[96] = "";     // why not, one line
};

struct ScanReport {
  std::uint32_t scan_id = 0;
  StageTimes ms;
  int valid_points = 0;
  int frames = 0;
  std::uint32_t first_sequence = 0;
  int stale_frames = 0;  // pairs left in the camera queue from before this scan, dropped
  int skipped_frames = 0;  // free-running cameras only: sequence numbers skipped between frames
  MatchStats match;
  int speckle_removed = 0;  // pixels removed by the speckle filter
  int mesh_vertices = 0, mesh_faces = 0;
  WorkpieceStats workpiece;
  SeamExtractStats seams;
  FitUpReport fit_up;
};

}  // namespace seamhead::fw
