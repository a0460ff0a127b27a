#include "firmware/replay_system.h"

#include <vector>

#include "firmware/outputs.h"
#include "firmware/rectification.h"

namespace seamhead::fw {

Status ReplaySystem::Configure(const std::string& dir, const ScanConfig& config) {
  config_ = config;
  SH_ASSIGN_OR_RETURN(const StereoCalibration calib, LoadCalibration(dir + "/calib.yaml"));
  SH_ASSIGN_OR_RETURN(const CaptureManifest manifest, LoadCaptureManifest(dir + "/capture.yaml"));
  if (manifest.has_working_range) {
    config_.near_mm = manifest.near_mm;
    config_.far_mm = manifest.far_mm;
  }
  FramePlan plan;
  std::vector<hal::Illumination> roles;
  int pattern = 0;
  for (const CaptureFrame& f : manifest.frames) {
    roles.push_back(f.role);
    plan.frames[plan.count++] = {f.role, f.role == hal::Illumination::kPattern ? pattern++ : 0};
  }
  if (pattern < 2)
    return Status::Error(Code::kInvalidArgument,
                         "%s/capture.yaml: %d pattern frames, matching needs 2 or more", dir.c_str(),
                         pattern);
  if (pattern > limits::kMaxPatternFrames)
    return Status::Error(Code::kOutOfRange, "%s/capture.yaml: %d pattern frames, at most %d", dir.c_str(),
                         pattern, limits::kMaxPatternFrames);
  SH_TRY(head_->Configure(calib.width, calib.height, roles));
  SH_TRY(LoadCaptureImages(dir, manifest, calib.width, calib.height, head_.get()));
  SH_ASSIGN_OR_RETURN(const Rectification rect, ComputeRectification(calib, config_.rectify_alpha));
  return engine_.Configure(calib, rect, config_, plan, head_->camera(), head_->projector(),
                           head_->camera_trigger(), &pool_);
}

}  // namespace seamhead::fw
