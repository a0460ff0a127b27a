// seamhead scan / replay.
#include <cstdio>
#include <cstdlib>
#include <string>

#include "firmware/cli.h"
#include "firmware/config_files.h"
#include "firmware/handeye.h"
#include "firmware/outputs.h"
#include "firmware/replay_system.h"
#include "firmware/sim_system.h"

namespace seamhead::cli {
namespace {

void Progress(void*, const char* stage, double ms) {
  std::fprintf(stderr, "[seamhead] %-12s %9.1f ms\n", stage, ms);
}

Status WriteOutputs(const Options& o, const fw::ScanReport& r, fw::ScanEngine& engine,
                    const fw::ResultExtras& x) {
  SH_TRY(fw::MakeDirectory(o.out));
  SH_TRY(fw::WriteDisparityPng(o.out + "/disparity.png", engine.disparity(),
                               fw::DisparityPngOffset(engine.matcher_config())));
  SH_TRY(fw::WritePly(o.out + "/cloud.ply", engine.points()));
  return fw::WriteResultJson(o.out + "/result.json", r, engine, x);
}

void PrintSummary(const Options& o, const fw::ScanReport& r) {
  std::fprintf(stderr, "[seamhead] scan %u: %d frames, %d valid points, total %.1f ms\n", r.scan_id, r.frames,
               r.valid_points, r.ms.total);
  std::fprintf(stderr, "[seamhead] wrote %s/{cloud.ply, disparity.png, result.json}\n", o.out.c_str());
}

}  // namespace

int RunScan(const Options& o) {
  std::fprintf(stderr, "[seamhead] rig %s, scene %s, config %s\n", o.rig.c_str(), o.scene.c_str(),
               o.config.c_str());
  Result<sim::RigConfig> rig = fw::LoadRig(o.rig);
  if (!rig.ok()) return Fail(rig.status());
  Result<sim::Scene> scene = fw::LoadScene(o.scene);
  if (!scene.ok()) return Fail(scene.status());
  Result<fw::ScanConfig> config = fw::LoadScanConfig(o.config);
  if (!config.ok()) return Fail(config.status());
  StereoCalibration calib;
  if (!o.calib.empty()) {
    Result<StereoCalibration> c = fw::LoadCalibration(o.calib);
    if (!c.ok()) return Fail(c.status());
    calib = *c;
  }
  if (!o.flange.empty()) {
    // The head rides on the robot: the simulated robot holds the flange there,
    // and points reach the base frame through T_flange_cam.
    Result<Eigen::Isometry3d> flange = fw::ParseFlangePose(o.flange);
    if (!flange.ok()) return Fail(flange.status());
    if (o.calib.empty()) {  // the true hand-eye of the simulated rig
      calib = fw::TrueCalibration(*rig);
      calib.has_flange_from_cam = true;
      calib.flange_from_cam = (rig->flange_from_head * rig->head_from_left).matrix();
    }
    if (Status s = fw::ApplyFlangePose(*flange, &calib, &*rig); !s.ok())
      return Fail(s.WithContext("%s: ", o.calib.c_str()));
  }
  const bool use_calib = !o.calib.empty() || !o.flange.empty();
  fw::SimSystem sys;
  std::fprintf(stderr, "[seamhead] configuring simulated head (tracing the scene, building tables)...\n");
  if (Status s = sys.Configure(*rig, *scene, *config, use_calib ? &calib : nullptr); !s.ok()) return Fail(s);
  const SssdConfig& m = sys.engine().matcher_config();
  std::fprintf(stderr, "[seamhead] %d frames per scan, disparities %d..%d, window %dx%d\n",
               sys.engine().plan().count, m.min_disparity, m.min_disparity + m.num_disparities - 1,
               2 * m.window_radius + 1, 2 * m.window_radius + 1);
  sys.engine().SetProgress(Progress, nullptr);
  fw::ScanReport report;
  if (Status s = sys.engine().Scan(&report); !s.ok()) return Fail(s);
  Image<float> error_map;
  const fw::DepthReport depth = sys.Evaluate(&error_map);
  fw::ResultExtras extras{"sim:" + o.scene, ""};
  if (Status s = WriteOutputs(o, report, sys.engine(), extras); !s.ok()) return Fail(s);
  {
    std::FILE* f = std::fopen((o.out + "/report.json").c_str(), "w");
    if (!f) return Fail(Status::Error(Code::kUnavailable, "%s/report.json: cannot write", o.out.c_str()));
    std::fprintf(f, "{\n  \"scene\": \"%s\",\n%s\n}\n", o.scene.c_str(), fw::DepthReportJson(depth).c_str());
    std::fclose(f);
  }
  if (Status s = fw::WriteErrorMap(o.out + "/depth_error.png", error_map.view(), 1.0); !s.ok())
    return Fail(s);
  if (std::getenv("SEAMHEAD_DUMP_ERROR"))
    (void)fw::WriteFloatImage(o.out + "/depth_error.f32", error_map.view());
  if (!o.save_capture.empty()) {
    if (Status s = fw::SaveCapture(o.save_capture, sys.engine(), sys.config().near_mm, sys.config().far_mm);
        !s.ok())
      return Fail(s);
    std::fprintf(stderr, "[seamhead] capture saved to %s (replay with: seamhead replay %s --out <dir>)\n",
                 o.save_capture.c_str(), o.save_capture.c_str());
  }
  PrintSummary(o, report);
  std::fprintf(
      stderr,
      "[seamhead] depth vs truth: rms %.3f mm, mean |e| %.3f mm, p95 %.3f mm, valid %.2f %% of %d lit "
      "pixels, >1 mm %.3f %%\n",
      depth.rms_mm, depth.mean_abs_mm, depth.p95_mm, 100 * depth.valid_fraction, depth.truth_pixels,
      100 * depth.bad_1mm_fraction);
  return 0;
}

int RunReplay(const Options& o) {
  Result<fw::ScanConfig> config = fw::LoadScanConfig(o.config);
  if (!config.ok()) return Fail(config.status());
  fw::ReplaySystem sys;
  if (Status s = sys.Configure(o.capture, *config); !s.ok()) return Fail(s);
  sys.engine().SetProgress(Progress, nullptr);
  fw::ScanReport report;
  if (Status s = sys.engine().Scan(&report); !s.ok()) return Fail(s);
  if (Status s = WriteOutputs(o, report, sys.engine(), {"replay:" + o.capture, ""}); !s.ok()) return Fail(s);
  PrintSummary(o, report);
  return 0;
}

}  // namespace seamhead::cli
