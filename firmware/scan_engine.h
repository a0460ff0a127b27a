// The scan state machine: capture the frame plan through the HAL, rectify
// every frame with the fixed-point table, match with normalized SSSD and
// triangulate into the robot frame. Configure() allocates every buffer from
// the configuration; Scan() allocates nothing.
#pragma once

#include <array>
#include <cstdint>
#include <memory>

#include "algo/calibration.h"
#include "algo/core/executor.h"
#include "algo/core/image.h"
#include "algo/patterns.h"
#include "algo/rectify.h"
#include "algo/speckle.h"
#include "algo/sssd.h"
#include "algo/triangulate.h"
#include "config/limits.h"
#include "hal/camera.h"
#include "hal/digital_io.h"
#include "hal/projector.h"

namespace seamhead::fw {

struct FrameRole {
  hal::Illumination what = hal::Illumination::kPattern;
  int index = 0;  // pattern index for kPattern
};

struct FramePlan {
  std::array<FrameRole, limits::kMaxFramesPerScan> frames{};
  int count = 0;
  int patterns() const;
  int Find(hal::Illumination what) const;  // first frame with that role, or -1
};

// Patterns first (in sequence order), then uniform, then dark.
FramePlan MakeFramePlan(int pattern_frames, bool uniform, bool dark);
const char* RoleName(hal::Illumination what);

struct ScanConfig {
  SawtoothConfig patterns;
  bool capture_uniform = true;
  bool capture_dark = true;
  int frame_timeout_ms = 200;
  SssdConfig matcher;                  // disparity range is set from the working range
  double near_mm = 520, far_mm = 700;  // working range, depth along the rectified axis
  double rectify_alpha = 0.0;          // 0: only valid pixels, 1: all source pixels (stereoRectify)
  int speckle_min_region_px = 64;      // disparity regions smaller than this are removed (0: off)
  double speckle_max_step_px = 1.0;    // neighbours closer than this belong to one region
};

struct StageTimes {
  double capture = 0, rectify = 0, match = 0, filter = 0, triangulate = 0, total = 0;  // ms
};

struct ScanReport {
  std::uint32_t scan_id = 0;
  StageTimes ms;
  int valid_points = 0;
  int frames = 0;
  std::uint32_t first_sequence = 0;
  MatchStats match;
  int speckle_removed = 0;  // pixels removed by the speckle filter
};

// Called after each stage with its name and duration (ms). May be null.
using ProgressFn = void (*)(void* context, const char* stage, double ms);

class ScanEngine {
 public:
  enum class State {
    kUnconfigured,
    kIdle,
    kCapturing,
    kRectifying,
    kMatching,
    kFiltering,
    kTriangulating,
    kFault
  };

  Status Configure(const StereoCalibration& calib, const Rectification& rect, const ScanConfig& config,
                   const FramePlan& plan, hal::StereoCamera& camera, hal::Projector& projector,
                   hal::DigitalOut& trigger, Executor* executor = nullptr);
  // Runs one full scan. On error the state becomes kFault and the Status says
  // which frame or stage failed; buffers keep what was produced so far.
  Status Scan(ScanReport* report);
  void SetProgress(ProgressFn fn, void* context) {
    progress_ = fn;
    progress_ctx_ = context;
  }

  State state() const { return state_; }
  const FramePlan& plan() const { return plan_; }
  Gray8 raw(int frame, int cam) const { return raw_[2 * frame + cam].view(); }
  Gray8 rectified(int frame, int cam) const { return rect_[2 * frame + cam].view(); }
  ImageView<const float> disparity() const { return disparity_.view(); }
  const PointBuffer& points() const { return points_; }
  const RemapTable& remap(int cam) const { return remap_[cam]; }
  const Rectification& rectification() const { return rect_geom_; }
  const StereoCalibration& calibration() const { return calib_; }
  const SssdConfig& matcher_config() const { return matcher_.config(); }
  // Rectified left camera -> robot frame.
  const Eigen::Matrix4d& robot_from_rect() const { return robot_from_rect_; }

 private:
  Status Capture(ScanReport* report);
  static void RectifyTask(void* self, int index);
  Status Fail(Status s) {
    state_ = State::kFault;
    return s;
  }
  void Progress(const char* stage, double ms) {
    if (progress_) progress_(progress_ctx_, stage, ms);
  }

  State state_ = State::kUnconfigured;
  StereoCalibration calib_;
  Rectification rect_geom_;
  ScanConfig config_;
  FramePlan plan_;
  hal::StereoCamera* camera_ = nullptr;
  hal::Projector* projector_ = nullptr;
  hal::DigitalOut* trigger_ = nullptr;
  SerialExecutor serial_;
  Executor* executor_ = &serial_;
  Status rectify_status_[2 * limits::kMaxFramesPerScan];
  std::unique_ptr<Image<std::uint8_t>[]> raw_, rect_;
  std::array<RemapTable, 2> remap_;
  SssdMatcher matcher_;
  SpeckleFilter speckle_;
  std::array<Gray8, limits::kMaxPatternFrames> match_left_{}, match_right_{};
  Image<float> disparity_;
  std::unique_ptr<float[]> xyz_;
  std::unique_ptr<std::uint8_t[]> gray_;
  std::unique_ptr<std::int32_t[]> pixel_;
  PointBuffer points_;
  Eigen::Matrix4d robot_from_rect_ = Eigen::Matrix4d::Identity();
  std::uint32_t next_scan_id_ = 1;
  ProgressFn progress_ = nullptr;
  void* progress_ctx_ = nullptr;
};

// Disparity search window implied by a working range (depth in mm).
Status DisparityRange(const Rectification& rect, double near_mm, double far_mm, int* min_disparity,
                      int* num_disparities);

}  // namespace seamhead::fw
