// A finished scan as the operator page sees it, and the triple buffer that hands it from the scan
// thread to the page's threads.
//
// The scan thread copies what the page shows — the uniformly lit rectified pair, the disparity, the
// segment labels, the primitives, the seams, the report and the geometry that turns disparity into
// points — into a snapshot made at start-up: memcpy-sized work, no allocation, no lock. The page's
// threads rebuild everything else from it (points, mesh, JSON, JPEG) with the same algo/ code the
// pipeline runs, on their own time.
#pragma once

#include <Eigen/Core>
#include <array>
#include <atomic>
#include <cstdint>

#include "algo/calibration.h"
#include "algo/core/image.h"
#include "algo/core/status.h"
#include "algo/mesh.h"
#include "algo/primitives.h"
#include "algo/seam_path.h"
#include "config/limits.h"
#include "firmware/engine/scan_config.h"

namespace seamhead::fw {

class ScanEngine;

struct ScanSnapshot {
  std::uint64_t serial = 0;  // 1, 2, ... per snapshot published; 0: empty
  ScanReport report;
  int width = 0, height = 0;
  Image<std::uint8_t> left, right;  // the uniformly lit rectified pair (the first pattern pair without one)
  bool has_right = false;
  Image<float> disparity;      // rectified left grid, kInvalidDisparity where none
  Image<std::int32_t> labels;  // segment per pixel (0: none); valid when has_labels
  bool has_labels = false;
  std::array<Primitive, limits::kMaxPrimitives> primitives{};
  int primitive_count = 0;
  SeamSet seams;
  Rectification rect;
  Eigen::Matrix4d robot_from_rect = Eigen::Matrix4d::Identity();
  int pattern_frames = 0, min_disparity = 0, num_disparities = 0;
  bool mesh_enabled = false;
  MeshConfig mesh;
  // The job's fit-up check (what result.json reports of it; the taught points stay in the engine).
  int taught_points = 0;
  double min_gap_mm = 0, max_gap_mm = 0, max_mismatch_mm = 0, max_deviation_mm = 0;
  std::array<char, 256> taught_file{};

  // Sizes the buffers for width x height images (configure time; allocates).
  Status Configure(int width, int height);
  // Copies the engine's last scan. No allocation; kResourceExhausted when the engine's images are not
  // the configured size (the snapshot is then left empty).
  Status CopyFrom(const ScanReport& report, const ScanEngine& engine);
};

// Single writer, single reader; neither ever waits. The writer fills back() and publishes it; the
// reader takes the latest published snapshot, which stays its own until it takes the next one.
class SnapshotExchange {
 public:
  Status Configure(int width, int height);
  bool configured() const { return slots_[0].width > 0; }
  // Writer.
  ScanSnapshot& back() { return slots_[back_]; }
  void Publish();
  // Reader: the snapshot published last, or null when none has been published since the last call.
  const ScanSnapshot* TakeLatest();

 private:
  static constexpr int kFresh = 4;
  std::array<ScanSnapshot, 3> slots_;
  int back_ = 0;                  // writer's
  int front_ = 1;                 // reader's
  std::atomic<int> middle_{2};    // the slot in between, | kFresh when it holds an unread snapshot
  std::uint64_t serial_ = 0;      // writer's
};

}  // namespace seamhead::fw
