// The scan engine: drives the head's devices through the frame plan —
// projector shows frame k, waits for its ready handshake, the cameras are
// triggered, pair k arrives — and rectifies each borrowed pair with the
// fixed-point table while the next one is exposed, then hands the rectified
// frames to the measurement pipeline. Configure() allocates every buffer;
// Start() starts the cameras once; Scan() allocates nothing.
#pragma once

#include <array>
#include <atomic>
#include <cstdint>
#include <memory>

#include "algo/calibration.h"
#include "algo/core/executor.h"
#include "algo/core/image.h"
#include "algo/rectify.h"
#include "config/limits.h"
#include "firmware/engine/frame_plan.h"
#include "firmware/engine/scan_config.h"
#include "firmware/pipeline/measurement.h"
#include "hal/devices.h"

namespace seamhead::fw {

class ScanEngine {
 public:
  enum class State { kUnconfigured, kIdle, kCapturing, kProcessing, kFault };

  // Allocates frame buffers, remap tables and the pipeline; the devices must
  // outlive the engine (scan_request and clock may be null: no request line,
  // the steady clock). Does not touch the projector's pattern memory (see
  // UploadPatterns) nor start the cameras.
  Status Configure(const StereoCalibration& calib, const Rectification& rect, const ScanConfig& config,
                   const FramePlan& plan, const hal::Devices& devices, Executor* executor = nullptr);
  // Starts the cameras' streams (once, when the head starts) / stops them.
  Status Start();
  Status Stop();

  // Runs one full scan. On error the state becomes kFault and the Status says
  // which frame or stage failed; buffers keep what was produced so far. A
  // fault does not stop the cameras: the next Scan() first drops any stale
  // pair left in their queue. The report is filled as far as the scan got.
  Status Scan(ScanReport* report);
  void SetProgress(ProgressFn fn, void* context) {
    progress_ = fn;
    progress_ctx_ = context;
    pipeline_.SetProgress(fn, context);
  }

  // A flag another thread sets to abort the scan in progress: checked before every frame and between
  // pipeline stages; Scan() then returns kCancelled (the state becomes kIdle, not kFault). Null: none.
  void SetCancelFlag(const std::atomic<bool>* flag) {
    cancel_ = flag;
    pipeline_.SetCancelFlag(flag);
  }
  // The robot's flange pose in its base frame at the trigger, for a head carried by the robot: the
  // calibration's robot frame is then the flange frame, and the results come out in the base frame.
  // Identity (the default) leaves them in the calibration's robot frame. No allocation.
  void SetFlangePose(const Eigen::Matrix4d& base_from_flange) {
    pipeline_.SetRobotFromRect(base_from_flange * mount_from_rect_);
  }

  State state() const { return state_; }
  const FramePlan& plan() const { return plan_; }
  const ScanConfig& config() const { return config_; }
  // Raw frames are kept only with config.keep_raw_frames (else empty views).
  Gray8 raw(int frame, int cam) const {
    return raw_ ? raw_[2 * frame + cam].view() : Gray8{};
  }
  Gray8 rectified(int frame, int cam) const { return rect_[2 * frame + cam].view(); }
  ImageView<const float> disparity() const { return pipeline_.disparity(); }
  const PointBuffer& points() const { return pipeline_.points(); }
  const MeasurementPipeline& pipeline() const { return pipeline_; }
  std::span<const Primitive> primitives() const { return pipeline_.primitives(); }
  const RemapTable& remap(int cam) const { return remap_[cam]; }
  const Rectification& rectification() const { return rect_geom_; }
  const StereoCalibration& calibration() const { return calib_; }
  const SssdConfig& matcher_config() const { return pipeline_.matcher_config(); }
  ImageView<const std::uint8_t> rejections() const { return pipeline_.rejections(); }
  // Rectified left camera -> robot frame.
  const Eigen::Matrix4d& robot_from_rect() const { return pipeline_.robot_from_rect(); }
  const hal::Devices& devices() const { return devices_; }

 private:
  Status Capture(ScanReport* report);
  Status Expose(int frame, hal::TimeNs deadline);
  static void RectifyTask(void* self, int cam);
  Status Fail(Status s) {
    state_ = State::kFault;
    return s;
  }
  Status Cancelled(Status s) {
    state_ = State::kIdle;
    return s;
  }

  State state_ = State::kUnconfigured;
  StereoCalibration calib_;
  Rectification rect_geom_;
  ScanConfig config_;
  FramePlan plan_;
  hal::Devices devices_;
  hal::SteadyClock steady_;
  SerialExecutor serial_;
  Executor* executor_ = &serial_;
  std::unique_ptr<Image<std::uint8_t>[]> raw_, rect_;
  std::array<RemapTable, 2> remap_;
  // The pair being rectified (RectifyTask's inputs and outputs).
  hal::StereoFrame rectifying_;
  int rectifying_index_ = 0;
  Status rectify_status_[2];
  MeasurementPipeline pipeline_;
  std::array<Gray8, limits::kMaxPatternFrames> match_left_{}, match_right_{};
  std::uint32_t next_scan_id_ = 1;
  ProgressFn progress_ = nullptr;
  void* progress_ctx_ = nullptr;
  const std::atomic<bool>* cancel_ = nullptr;
  Eigen::Matrix4d mount_from_rect_ = Eigen::Matrix4d::Identity();  // robot (or flange) <- rectified left
};

// Renders the pattern sequence at the projector's size and stores it in its
// pattern memory (configure time; allocates).
Status UploadPatterns(const PatternConfig& patterns, hal::Projector& projector);

}  // namespace seamhead::fw
