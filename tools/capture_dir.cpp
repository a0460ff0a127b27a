#include "tools/capture_dir.h"

#include <cstdio>

#include "tools/image_files.h"

namespace seamhead::tools {

Status SaveCapture(const std::string& dir, const fw::ScanEngine& engine, double near_mm, double far_mm) {
  if (engine.raw(0, 0).empty())
    return Status::Error(Code::kFailedPrecondition, "%s: the scan kept no raw frames (keep_raw_frames off)",
                         dir.c_str());
  SH_TRY(MakeDirectory(dir));
  SH_TRY(SaveCalibration(dir + "/calib.yaml", engine.calibration(), &engine.rectification()));
  CaptureManifest m;
  m.has_working_range = true;
  m.near_mm = near_mm;
  m.far_mm = far_mm;
  const fw::FramePlan& plan = engine.plan();
  for (int i = 0; i < plan.count; ++i) {
    char l[64], r[64];
    std::snprintf(l, sizeof l, "frame%02d_left.png", i);
    std::snprintf(r, sizeof r, "frame%02d_right.png", i);
    SH_TRY(WriteGrayPng(dir + "/" + l, engine.raw(i, 0)));
    SH_TRY(WriteGrayPng(dir + "/" + r, engine.raw(i, 1)));
    m.frames.push_back({l, r, plan.frames[i].what});
  }
  return SaveCaptureManifest(dir + "/capture.yaml", m);
}

Status LoadCaptureImages(const std::string& dir, const CaptureManifest& manifest, int width, int height,
                         replay::ReplayHead* head) {
  for (std::size_t i = 0; i < manifest.frames.size(); ++i) {
    for (int cam = 0; cam < 2; ++cam) {
      const std::string& name = cam == 0 ? manifest.frames[i].left : manifest.frames[i].right;
      char what[48];
      std::snprintf(what, sizeof what, "frame %zu %s", i, cam == 0 ? "left" : "right");
      SH_TRY(ReadGrayImage(dir + "/" + name, width, height, what, head->frame(static_cast<int>(i), cam)));
    }
  }
  return Status::Ok();
}

}  // namespace seamhead::tools
