#include "firmware/targets/sim/sim_target.h"

#include "algo/stereo_rectify.h"

namespace seamhead::fw {

Status SimTarget::Configure(const sim::RigConfig& rig, const sim::Scene& scene, const ScanConfig& config,
                            const StereoCalibration* calib) {
  config_ = config;
  (void)engine_.Stop();
  SH_TRY(head_->Configure(rig, scene));
  head_->SetExecutor(&pool_);
  head_->SetClock(&clock_);
  SH_TRY(UploadPatterns(config.patterns, head_->projector()));
  const StereoCalibration c = calib ? *calib : sim::TrueCalibration(rig);
  SH_ASSIGN_OR_RETURN(const Rectification rect, ComputeRectification(c, config.rectify_alpha));
  const FramePlan plan =
      MakeFramePlan(PatternFrameCount(config.patterns), config.capture_uniform, config.capture_dark);
  hal::Devices devices;
  devices.camera = &head_->camera();
  devices.projector = &head_->projector();
  devices.camera_trigger = &head_->camera_trigger();
  devices.clock = &clock_;
  SH_TRY(engine_.Configure(c, rect, config, plan, devices, &pool_));
  return engine_.Start();
}

}  // namespace seamhead::fw
