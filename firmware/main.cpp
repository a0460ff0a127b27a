// seamhead command line: scan (simulated head), replay (saved capture).
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>

#include "firmware/config_files.h"
#include "firmware/outputs.h"
#include "firmware/replay_system.h"
#include "firmware/sim_system.h"

#ifndef SEAMHEAD_CONFIG_DIR
#define SEAMHEAD_CONFIG_DIR "config"
#endif

namespace {

using namespace seamhead;

constexpr const char* kUsage =
    "usage:\n"
    "  seamhead scan --sim <scene.yaml> --out <dir> [--rig <rig.yaml>] [--config <scan.yaml>]\n"
    "                [--calib <calib.yaml>] [--save-capture <dir>]\n"
    "  seamhead replay <capture-dir> --out <dir> [--config <scan.yaml>]\n"
    "defaults: --rig " SEAMHEAD_CONFIG_DIR "/rig.yaml, --config " SEAMHEAD_CONFIG_DIR "/scan.yaml\n";

struct Options {
  std::string command, scene, out, rig = SEAMHEAD_CONFIG_DIR "/rig.yaml",
                                   config = SEAMHEAD_CONFIG_DIR "/scan.yaml", calib, save_capture, capture;
};

int Usage(const char* why) {
  std::fprintf(stderr, "seamhead: %s\n%s", why, kUsage);
  return 2;
}

int Fail(const Status& s) {
  std::fprintf(stderr, "seamhead: error: %s\n", s.message());
  return 1;
}

void Progress(void*, const char* stage, double ms) { std::fprintf(stderr, "[seamhead] %-12s %9.1f ms\n", stage, ms); }

Status WriteOutputs(const Options& o, const fw::ScanReport& r, fw::ScanEngine& engine, const fw::ResultExtras& x) {
  SH_TRY(fw::MakeDirectory(o.out));
  SH_TRY(fw::WriteDisparityPng(o.out + "/disparity.png", engine.disparity(), fw::DisparityPngOffset(engine.matcher_config())));
  SH_TRY(fw::WritePly(o.out + "/cloud.ply", engine.points()));
  return fw::WriteResultJson(o.out + "/result.json", r, engine, x);
}

void PrintSummary(const Options& o, const fw::ScanReport& r) {
  std::fprintf(stderr, "[seamhead] scan %u: %d frames, %d valid points, total %.1f ms\n", r.scan_id, r.frames,
               r.valid_points, r.ms.total);
  std::fprintf(stderr, "[seamhead] wrote %s/{cloud.ply, disparity.png, result.json}\n", o.out.c_str());
}

int RunScan(const Options& o) {
  std::fprintf(stderr, "[seamhead] rig %s, scene %s, config %s\n", o.rig.c_str(), o.scene.c_str(), o.config.c_str());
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
  fw::SimSystem sys;
  std::fprintf(stderr, "[seamhead] configuring simulated head (tracing the scene, building tables)...\n");
  if (Status s = sys.Configure(*rig, *scene, *config, o.calib.empty() ? nullptr : &calib); !s.ok()) return Fail(s);
  const SssdConfig& m = sys.engine().matcher_config();
  std::fprintf(stderr, "[seamhead] %d frames per scan, disparities %d..%d, window %dx%d\n", sys.engine().plan().count,
               m.min_disparity, m.min_disparity + m.num_disparities - 1, 2 * m.window_radius + 1,
               2 * m.window_radius + 1);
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
  if (Status s = fw::WriteErrorMap(o.out + "/depth_error.png", error_map.view(), 1.0); !s.ok()) return Fail(s);
  if (std::getenv("SEAMHEAD_DUMP_ERROR")) (void)fw::WriteFloatImage(o.out + "/depth_error.f32", error_map.view());
  if (!o.save_capture.empty()) {
    if (Status s = fw::SaveCapture(o.save_capture, sys.engine(), sys.config().near_mm, sys.config().far_mm); !s.ok())
      return Fail(s);
    std::fprintf(stderr, "[seamhead] capture saved to %s (replay with: seamhead replay %s --out <dir>)\n",
                 o.save_capture.c_str(), o.save_capture.c_str());
  }
  PrintSummary(o, report);
  std::fprintf(stderr,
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

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) return Usage("no command");
  Options o;
  o.command = argv[1];
  if (o.command == "--help" || o.command == "-h" || o.command == "help") {
    std::fputs(kUsage, stdout);
    return 0;
  }
  for (int i = 2; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&](std::string* dst) {
      if (i + 1 >= argc) return false;
      *dst = argv[++i];
      return true;
    };
    bool ok = true;
    if (a == "--sim") ok = value(&o.scene);
    else if (a == "--out") ok = value(&o.out);
    else if (a == "--rig") ok = value(&o.rig);
    else if (a == "--config") ok = value(&o.config);
    else if (a == "--calib") ok = value(&o.calib);
    else if (a == "--save-capture") ok = value(&o.save_capture);
    else if (!a.empty() && a[0] != '-' && o.capture.empty()) o.capture = a;
    else return Usage(("unknown argument '" + a + "'").c_str());
    if (!ok) return Usage(("'" + a + "' needs a value").c_str());
  }
  if (o.command == "scan") {
    if (o.scene.empty()) return Usage("scan needs --sim <scene.yaml>");
    if (o.out.empty()) return Usage("scan needs --out <dir>");
    return RunScan(o);
  }
  if (o.command == "replay") {
    if (o.capture.empty()) return Usage("replay needs a capture directory");
    if (o.out.empty()) return Usage("replay needs --out <dir>");
    return RunReplay(o);
  }
  return Usage(("unknown command '" + o.command + "'").c_str());
}
