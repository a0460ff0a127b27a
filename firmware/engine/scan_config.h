// Settings of one scan: patterns, capture timing, matcher, working range,
// filters. Read from scan.yaml (docs/config.md) by firmware/config.
#pragma once

#include <cstdint>

#include "algo/diffusion.h"
#include "algo/mesh.h"
#include "algo/patterns.h"
#include "algo/sssd.h"
#include "algo/triangulate.h"
#include "algo/workpiece_model.h"

namespace seamhead::fw {

struct ScanConfig {
  SawtoothConfig patterns;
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
  // Host option (not in scan.yaml): also keep every raw frame, for saving a
  // replayable capture. The head keeps only rectified frames.
  bool keep_raw_frames = false;
};

struct StageTimes {
  double capture = 0;      // waiting for projector and cameras (rectification overlaps it)
  double rectify = 0;      // rectifying the pairs as they arrive
  double match = 0, filter = 0, smooth = 0, triangulate = 0, mesh = 0, segment = 0, fit = 0;
  double total = 0;        // ms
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
};

}  // namespace seamhead::fw
