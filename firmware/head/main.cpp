// seamhead-head: the sensor head's own executable. Configures the head from
// one file and runs scans through the same engine and pipeline as every
// target. No OpenCV, no host tools: only device code is linked.
//
//   seamhead-head --config <head.yaml> --once [--out <dir>]
//   seamhead-head --version
#include <cstdio>
#include <cstring>
#include <memory>
#include <string>

#include "firmware/config/config_files.h"
#include "firmware/head/head_config.h"
#include "firmware/result/ply.h"
#include "firmware/result/result_json.h"
#include "firmware/targets/sim/sim_target.h"
#include "firmware/targets/sim/sim_files.h"

#ifndef SEAMHEAD_VERSION
#define SEAMHEAD_VERSION "0.0.0"
#endif

namespace {

using namespace seamhead;

constexpr const char* kUsage =
    "usage: seamhead-head --config <head.yaml> --once [--out <dir>]\n"
    "       seamhead-head --version\n"
    "  --config  the head's configuration (backend, calibration, scan settings), see docs/config.md\n"
    "  --once    run one scan, print its summary and exit\n"
    "  --out     with --once: write <dir>/result.json and <dir>/cloud.ply\n";

int Usage(const char* why) {
  std::fprintf(stderr, "seamhead-head: %s\n%s", why, kUsage);
  return 2;
}

int Fail(const Status& s) {
  std::fprintf(stderr, "seamhead-head: error: %s\n", s.message());
  return 1;
}

void Progress(void*, const char* stage, double ms) {
  std::fprintf(stderr, "[seamhead-head] %-12s %9.1f ms\n", stage, ms);
}

int RunOnce(const fw::HeadConfig& config, const std::string& out) {
  Result<sim::RigConfig> rig = fw::LoadRig(config.sim_rig);
  if (!rig.ok()) return Fail(rig.status());
  Result<sim::Scene> scene = fw::LoadScene(config.sim_scene);
  if (!scene.ok()) return Fail(scene.status());
  StereoCalibration calib = sim::TrueCalibration(*rig);
  if (!config.calibration_is_rig_truth) {
    Result<StereoCalibration> c = fw::LoadCalibration(config.calibration);
    if (!c.ok()) return Fail(c.status());
    calib = *c;
  }
  std::fprintf(stderr, "[seamhead-head] backend sim: rig %s, scene %s; calibration %s\n", config.sim_rig.c_str(),
               config.sim_scene.c_str(), config.calibration_is_rig_truth ? "rig truth" : config.calibration.c_str());
  auto target = std::make_unique<fw::SimTarget>(config.threads);
  if (Status s = target->Configure(*rig, *scene, config.scan, &calib); !s.ok()) return Fail(s);
  fw::ScanEngine& engine = target->engine();
  const SssdConfig& m = engine.matcher_config();
  std::fprintf(stderr, "[seamhead-head] %d frames per scan, disparities %d..%d, working range %g..%g mm\n",
               engine.plan().count, m.min_disparity, m.min_disparity + m.num_disparities - 1, config.scan.near_mm,
               config.scan.far_mm);
  engine.SetProgress(Progress, nullptr);
  fw::ScanReport report;
  if (Status s = engine.Scan(&report); !s.ok()) return Fail(s.WithContext("scan %u: ", report.scan_id));
  std::fprintf(stderr, "[seamhead-head] scan %u: %d frames, %d valid points, total %.1f ms\n", report.scan_id,
               report.frames, report.valid_points, report.ms.total);
  if (!out.empty()) {
    if (Status s = fw::MakeDirectory(out); !s.ok()) return Fail(s);
    if (Status s = fw::WritePly(out + "/cloud.ply", engine.points()); !s.ok()) return Fail(s);
    if (Status s = fw::WriteJsonFile(out + "/result.json", fw::ResultJson(report, engine, "sim:" + config.sim_scene));
        !s.ok())
      return Fail(s);
    std::fprintf(stderr, "[seamhead-head] wrote %s/{result.json, cloud.ply}\n", out.c_str());
  }
  (void)engine.Stop();
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  std::string config_path, out;
  bool once = false;
  for (int i = 1; i < argc; ++i) {
    const char* a = argv[i];
    auto value = [&](std::string* dst) {
      if (i + 1 >= argc) return false;
      *dst = argv[++i];
      return true;
    };
    if (!std::strcmp(a, "--version")) {
      std::printf("seamhead-head %s\n", SEAMHEAD_VERSION);
      return 0;
    } else if (!std::strcmp(a, "--help") || !std::strcmp(a, "-h")) {
      std::fputs(kUsage, stdout);
      return 0;
    } else if (!std::strcmp(a, "--config")) {
      if (!value(&config_path)) return Usage("--config needs a file");
    } else if (!std::strcmp(a, "--out")) {
      if (!value(&out)) return Usage("--out needs a directory");
    } else if (!std::strcmp(a, "--once")) {
      once = true;
    } else {
      return Usage((std::string("unknown argument '") + a + "'").c_str());
    }
  }
  if (config_path.empty()) return Usage("--config <head.yaml> is required");
  if (!once) return Usage("--once is required (the long-running service is not built yet)");
  Result<fw::HeadConfig> config = fw::LoadHeadConfig(config_path);
  if (!config.ok()) return Fail(config.status());
  return RunOnce(*config, out);
}
