// seamhead-head: the sensor head's own executable. Configures the head from
// one file and runs scans through the same engine and pipeline as every
// target. No OpenCV, no host tools: only device code is linked.
//
//   seamhead-head --config <head.yaml> --once [--out <dir>]
//   seamhead-head --config <head.yaml> --probe
//   seamhead-head --version
#include <cstdio>
#include <cstring>
#include <memory>
#include <string>

#include "config/limits.h"
#include "firmware/config/config_files.h"
#include "firmware/head/head_config.h"
#include "firmware/config/seam_file.h"
#include "firmware/result/ply.h"
#include "firmware/result/result_json.h"
#include "firmware/targets/linux/linux_target.h"
#include "firmware/targets/sim/sim_files.h"
#include "firmware/targets/sim/sim_target.h"

#ifndef SEAMHEAD_VERSION
#define SEAMHEAD_VERSION "0.0.0"
#endif

namespace {

using namespace seamhead;

constexpr const char* kUsage =
    "usage: seamhead-head --config <head.yaml> --once [--out <dir>]\n"
    "       seamhead-head --config <head.yaml> --probe\n"
    "       seamhead-head --version\n"
    "  --config  the head's configuration (backend, devices, calibration, scan), see docs/config.md\n"
    "  --once    run one scan, print its summary and exit\n"
    "  --out     with --once: write <dir>/result.json and <dir>/cloud.ply\n"
    "  --probe   list the cameras with their formats and the GPIO chips and lines the configuration\n"
    "            uses (opens no stream, requests no line) and exit\n";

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

// The common tail of every backend: one scan, its summary, the files.
int ScanOnce(fw::ScanEngine& engine, const fw::HeadConfig& config, const std::string& out,
             const std::string& source) {
  const SssdConfig& m = engine.matcher_config();
  std::fprintf(stderr, "[seamhead-head] %d frames per scan, disparities %d..%d, working range %g..%g mm\n",
               engine.plan().count, m.min_disparity, m.min_disparity + m.num_disparities - 1,
               config.scan.near_mm, config.scan.far_mm);
  engine.SetProgress(Progress, nullptr);
  fw::ScanReport report;
  if (Status s = engine.Scan(&report); !s.ok()) return Fail(s.WithContext("scan %u: ", report.scan_id));
  std::fprintf(stderr, "[seamhead-head] scan %u: %d frames, %d valid points, total %.1f ms\n", report.scan_id,
               report.frames, report.valid_points, report.ms.total);
  if (!out.empty()) {
    if (Status s = fw::MakeDirectory(out); !s.ok()) return Fail(s);
    if (Status s = fw::WritePly(out + "/cloud.ply", engine.points()); !s.ok()) return Fail(s);
    if (engine.config().mesh_enabled)
      if (Status s = fw::WriteMeshPly(out + "/mesh.ply", engine.pipeline().mesh()); !s.ok()) return Fail(s);
    if (Status s = fw::WriteSeamFiles(out, engine.pipeline().seams()); !s.ok()) return Fail(s);
    if (Status s = fw::WriteJsonFile(out + "/result.json", fw::ResultJson(report, engine, source)); !s.ok())
      return Fail(s);
    std::fprintf(stderr, "[seamhead-head] wrote %s/{result.json, cloud.ply}\n", out.c_str());
  }
  return 0;
}

int RunSim(const fw::HeadConfig& config, const std::string& out) {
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
  std::fprintf(stderr, "[seamhead-head] backend sim: rig %s, scene %s; calibration %s\n",
               config.sim_rig.c_str(), config.sim_scene.c_str(),
               config.calibration_is_rig_truth ? "rig truth" : config.calibration.c_str());
  auto target = std::make_unique<fw::SimTarget>(config.threads);
  if (Status s = target->Configure(*rig, *scene, config.scan, &calib); !s.ok()) return Fail(s);
  const int rc = ScanOnce(target->engine(), config, out, "sim:" + config.sim_scene);
  (void)target->engine().Stop();
  return rc;
}

int RunV4l2(const fw::HeadConfig& config, const std::string& out) {
  Result<StereoCalibration> calib = fw::LoadCalibration(config.calibration);
  if (!calib.ok()) return Fail(calib.status());
  std::fprintf(stderr, "[seamhead-head] backend v4l2: calibration %s (%dx%d)\n", config.calibration.c_str(),
               calib->width, calib->height);
  auto target = std::make_unique<fw::LinuxTarget>(config.threads);
  if (Status s = target->Configure(config.linux_devices, *calib, config.scan); !s.ok()) return Fail(s);
  target->Describe(stderr);
  fw::ScanEngine& engine = target->engine();
  const std::string source =
      std::string("v4l2:") + target->camera().device_path(0) + "+" + target->camera().device_path(1);
  const int rc = ScanOnce(engine, config, out, source);
  const hal::CameraCounters c = target->camera().counters();
  std::fprintf(
      stderr,
      "[seamhead-head] camera counters: frames %u, dropped %u, timeouts %u, out_of_order %u, restarts %u, "
      "reopens %u\n",
      c.frames, c.dropped, c.timeouts, c.out_of_order, c.restarts, c.reopens);
  (void)engine.Stop();
  return rc;
}

int RunOnce(const fw::HeadConfig& config, const std::string& out) {
  switch (config.backend) {
    case fw::HeadConfig::Backend::kSim:
      return RunSim(config, out);
    case fw::HeadConfig::Backend::kV4l2:
      return RunV4l2(config, out);
  }
  return Fail(Status::Error(Code::kInternal, "backend %d has no target", static_cast<int>(config.backend)));
}

// Lists what the configuration would use; opens no stream. Exit 0 when the
// listing was made, whatever it found (missing devices are marked NOT FOUND).
int Probe(const fw::HeadConfig& config) {
  std::printf("seamhead-head %s: probe of %s (backend %s)\n", SEAMHEAD_VERSION, config.file.c_str(),
              fw::BackendName(config.backend));
  if (config.backend == fw::HeadConfig::Backend::kV4l2) {
    (void)fw::ProbeLinuxDevices(stdout, config.linux_devices);
    return 0;
  }
  Result<sim::RigConfig> rig = fw::LoadRig(config.sim_rig);
  if (!rig.ok()) return Fail(rig.status());
  std::printf("cameras (simulated, rig %s):\n", config.sim_rig.c_str());
  const CameraModel* cams[2] = {&rig->left, &rig->right};
  const char* roles[2] = {"left", "right"};
  for (int i = 0; i < 2; ++i)
    std::printf("camera %-5s sim -> %dx%d GREY, f %.1f px, frame period %.3f ms\n", roles[i], cams[i]->width,
                cams[i]->height, cams[i]->fx, rig->radiometry.frame_period_ms);
  std::printf(
      "gpio lines (simulated):\n  %-15s sim (exposes both cameras on its rising edge)\n"
      "  %-15s none\n",
      "trigger", "scan_request");
  std::printf("projector: sim %dx%d, pattern memory for %d patterns\n", rig->projector.width,
              rig->projector.height, limits::kMaxPatternFrames);
  std::printf("scene: %s\n", config.sim_scene.c_str());
  std::printf("probe: all simulated devices present\n");
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  std::string config_path, out;
  bool once = false, probe = false;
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
    } else if (!std::strcmp(a, "--probe")) {
      probe = true;
    } else {
      return Usage((std::string("unknown argument '") + a + "'").c_str());
    }
  }
  if (config_path.empty()) return Usage("--config <head.yaml> is required");
  if (once && probe) return Usage("give --once or --probe, not both");
  if (!once && !probe)
    return Usage("--once or --probe is required (the long-running service is not built yet)");
  if (probe && !out.empty()) return Usage("--out goes with --once");
  Result<fw::HeadConfig> config = fw::LoadHeadConfig(config_path);
  if (!config.ok()) return Fail(config.status());
  return probe ? Probe(*config) : RunOnce(*config, out);
}
