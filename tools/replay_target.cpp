#include "tools/replay_target.h"

#include <vector>

#include "algo/stereo_rectify.h"
#include "firmware/config/config_files.h"
#include "tools/capture_dir.h"

namespace seamhead::tools {

Status ReplayTarget::Configure(const std::string& dir, const fw::ScanConfig& config) {
  config_ = config;
  SH_ASSIGN_OR_RETURN(const StereoCalibration calib, fw::LoadCalibration(dir + "/calib.yaml"));
  SH_ASSIGN_OR_RETURN(const CaptureManifest manifest, LoadCaptureManifest(dir + "/capture.yaml"));
  if (manifest.has_working_range) {
    config_.near_mm = manifest.near_mm;
    config_.far_mm = manifest.far_mm;
  }
  fw::FramePlan plan;
  std::vector<hal::Illumination> roles;
  int pattern = 0;
  for (const CaptureFrame& f : manifest.frames) {
    roles.push_back(f.role);
    plan.frames[plan.count++] = {f.role, f.role == hal::Illumination::kPattern ? pattern++ : 0};
  }
  if (pattern < 2)
    return Status::Error(Code::kInvalidArgument, "%s/capture.yaml: %d pattern frames, matching needs 2 or more",
                         dir.c_str(), pattern);
  if (pattern > limits::kMaxPatternFrames)
    return Status::Error(Code::kOutOfRange, "%s/capture.yaml: %d pattern frames, at most %d", dir.c_str(), pattern,
                         limits::kMaxPatternFrames);
  SH_TRY(head_->Configure(calib.width, calib.height, roles));
  SH_TRY(LoadCaptureImages(dir, manifest, calib.width, calib.height, head_.get()));
  SH_ASSIGN_OR_RETURN(const Rectification rect, ComputeRectification(calib, config_.rectify_alpha));
  hal::Devices devices;
  devices.camera = &head_->camera();
  devices.projector = &head_->projector();
  devices.camera_trigger = &head_->camera_trigger();
  devices.clock = &clock_;
  SH_TRY(engine_.Configure(calib, rect, config_, plan, devices, &pool_));
  return engine_.Start();
}

}  // namespace seamhead::tools
