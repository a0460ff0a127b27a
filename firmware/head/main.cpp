// seamhead-head: the sensor head's own executable. Configures the head from
// one file and runs scans through the same engine and pipeline as every
// target. No OpenCV, no host tools: only device code is linked.
//
//   seamhead-head --config <head.yaml> [--sim <scene.yaml>]          the service
//   seamhead-head --config <head.yaml> [--sim <scene.yaml>] --once [--out <dir>]
//   seamhead-head --config <head.yaml> --probe
//   seamhead-head --version
#include <signal.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <ctime>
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
#include "firmware/service/head_service.h"
#include "firmware/service/links.h"
#include "firmware/service/log.h"
#include "firmware/service/sd_notify.h"
#include "firmware/web/web_server.h"

#ifndef SEAMHEAD_VERSION
#define SEAMHEAD_VERSION "0.0.0"
#endif

namespace {

using namespace seamhead;

constexpr const char* kUsage =
    "usage: seamhead-head --config <head.yaml> [--sim <scene.yaml>]\n"
    "       seamhead-head --config <head.yaml> [--sim <scene.yaml>] --once [--out <dir>]\n"
    "       seamhead-head --config <head.yaml> --probe\n"
    "       seamhead-head --version\n"
    "  --config  the head's configuration (backend, devices, calibration, scan, service, modbus, can, jobs),\n"
    "            see docs/config.md and docs/service.md\n"
    "  (none)    run as a service: scans on command from Modbus TCP, CAN or the scan-request line until\n"
    "            SIGTERM (docs/service.md); SIGUSR1 stalls / resumes the simulated cameras (fault test)\n"
    "  --sim     run on the simulated head looking at this scene, whatever the configured backend\n"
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

// The files of one scan in `dir`: cloud.ply, mesh.ply (mesh on), seam_<i>.csv, and result.json last,
// written under another name and renamed, so that a reader never finds half of it.
Status WriteResultFiles(const std::string& dir, const fw::ScanReport& report, const fw::ScanEngine& engine,
                        const std::string& source) {
  SH_TRY(fw::MakeDirectory(dir));
  SH_TRY(fw::WritePly(dir + "/cloud.ply", engine.points()));
  if (engine.config().mesh_enabled) SH_TRY(fw::WriteMeshPly(dir + "/mesh.ply", engine.pipeline().mesh()));
  SH_TRY(fw::WriteSeamFiles(dir, engine.pipeline().seams()));
  SH_TRY(fw::WriteJsonFile(dir + "/result.json.tmp", fw::ResultJson(report, engine, source)));
  if (std::rename((dir + "/result.json.tmp").c_str(), (dir + "/result.json").c_str()) != 0)
    return Status::Error(Code::kUnavailable, "%s/result.json: rename failed: %s", dir.c_str(), std::strerror(errno));
  return Status::Ok();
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
    if (Status s = WriteResultFiles(out, report, engine, source); !s.ok()) return Fail(s);
    std::fprintf(stderr, "[seamhead-head] wrote %s/{result.json, cloud.ply}\n", out.c_str());
  }
  return 0;
}

// The simulated head's files: rig, scene and the calibration (the rig's truth or a file).
struct SimFiles {
  sim::RigConfig rig;
  sim::Scene scene;
  StereoCalibration calib;
};

Result<SimFiles> LoadSimFiles(const fw::HeadConfig& config) {
  SimFiles f;
  SH_ASSIGN_OR_RETURN(f.rig, fw::LoadRig(config.sim_rig));
  SH_ASSIGN_OR_RETURN(f.scene, fw::LoadScene(config.sim_scene));
  if (config.calibration_is_rig_truth) {
    f.calib = sim::TrueCalibration(f.rig);
  } else {
    SH_ASSIGN_OR_RETURN(f.calib, fw::LoadCalibration(config.calibration));
  }
  return f;
}

int RunSim(const fw::HeadConfig& config, const std::string& out) {
  Result<SimFiles> files = LoadSimFiles(config);
  if (!files.ok()) return Fail(files.status());
  std::fprintf(stderr, "[seamhead-head] backend sim: rig %s, scene %s; calibration %s\n",
               config.sim_rig.c_str(), config.sim_scene.c_str(),
               config.calibration_is_rig_truth ? "rig truth" : config.calibration.c_str());
  auto target = std::make_unique<fw::SimTarget>(config.threads);
  if (Status s = target->Configure(files->rig, files->scene, config.scan, &files->calib); !s.ok()) return Fail(s);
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


// ---------------------------------------------------------------------------------------------------
// The service.

std::uint32_t VersionNumber(const char* v) {
  unsigned a = 0, b = 0, c = 0;
  std::sscanf(v, "%u.%u.%u", &a, &b, &c);
  return (a & 0xFF) << 16 | (b & 0xFF) << 8 | (c & 0xFF);
}

class SimScanTarget final : public fw::ScanTarget {
 public:
  SimScanTarget(int threads, sim::RigConfig rig, sim::Scene scene, StereoCalibration calib)
      : target_(threads), rig_(std::move(rig)), scene_(std::move(scene)), calib_(calib) {}
  Status Configure(const fw::ScanConfig& scan) override { return target_.Configure(rig_, scene_, scan, &calib_); }
  fw::ScanEngine& engine() override { return target_.engine(); }
  sim::SimHead& head() { return target_.head(); }

 private:
  fw::SimTarget target_;
  sim::RigConfig rig_;
  sim::Scene scene_;
  StereoCalibration calib_;
};

class LinuxScanTarget final : public fw::ScanTarget {
 public:
  LinuxScanTarget(int threads, const fw::LinuxDevicesConfig& devices, StereoCalibration calib)
      : target_(threads), devices_(devices), calib_(calib) {}
  Status Configure(const fw::ScanConfig& scan) override {
    SH_TRY(target_.Configure(devices_, calib_, scan));
    target_.Describe(stderr);
    return Status::Ok();
  }
  fw::ScanEngine& engine() override { return target_.engine(); }
  hal::DigitalIn* scan_request() { return target_.scan_request(); }

 private:
  fw::LinuxTarget target_;
  fw::LinuxDevicesConfig devices_;
  StereoCalibration calib_;
};

comms::CommandSource ControlSource(const std::string& s) {
  if (s == "can") return comms::CommandSource::kCan;
  if (s == "gpio") return comms::CommandSource::kDigitalIo;
  if (s == "local") return comms::CommandSource::kHost;
  return comms::CommandSource::kModbus;
}

int RunService(const fw::HeadConfig& config) {
  const fw::ServiceSettings& set = config.service;
  // Signals are taken by this thread only (sigtimedwait below): block them before any thread starts.
  sigset_t signals;
  sigemptyset(&signals);
  for (int sig : {SIGTERM, SIGINT, SIGHUP, SIGUSR1}) sigaddset(&signals, sig);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);
  signal(SIGPIPE, SIG_IGN);  // a client gone mid-reply is an error value, not the end of the process

  std::unique_ptr<fw::ScanTarget> target;
  SimScanTarget* sim_target = nullptr;
  hal::DigitalIn* scan_request = nullptr;
  std::string source;
  int width = 0, height = 0;  // the head's images
  if (config.backend == fw::HeadConfig::Backend::kSim) {
    Result<SimFiles> files = LoadSimFiles(config);
    if (!files.ok()) return Fail(files.status());
    width = files->calib.width;
    height = files->calib.height;
    auto t = std::make_unique<SimScanTarget>(config.threads, std::move(files->rig), std::move(files->scene),
                                             files->calib);
    sim_target = t.get();
    target = std::move(t);
    source = "sim:" + config.sim_scene;
    fw::Log(fw::LogPriority::kInfo, "backend sim: rig %s, scene %s, calibration %s", config.sim_rig.c_str(),
            config.sim_scene.c_str(), config.calibration_is_rig_truth ? "rig truth" : config.calibration.c_str());
  } else {
    Result<StereoCalibration> calib = fw::LoadCalibration(config.calibration);
    if (!calib.ok()) return Fail(calib.status());
    width = calib->width;
    height = calib->height;
    auto t = std::make_unique<LinuxScanTarget>(config.threads, config.linux_devices, *calib);
    target = std::move(t);
    source = "v4l2";
  }

  std::vector<fw::Job> jobs;
  for (const fw::JobConfig& j : config.jobs)
    jobs.push_back(fw::Job{static_cast<std::uint16_t>(j.id), j.name, j.scan});
  fw::ServiceConfig sc;
  sc.control = ControlSource(set.control);
  sc.watchdog_ms = set.watchdog_ms;
  sc.abort_on_stop = set.abort_on_stop;
  sc.stop_timeout_ms = set.stop_timeout_ms;
  sc.flange_mounted = set.flange_mounted;
  fw::HeadService service(*target, sc, std::move(jobs));
  if (!set.results_dir.empty())
    service.SetResultHook([dir = set.results_dir, source](const fw::ScanReport& r, const fw::ScanEngine& e) {
      // Diagnostic output of every scan; a failure is a warning, the result is published anyway.
      if (Status st = WriteResultFiles(dir, r, e, source); !st.ok())
        fw::Log(fw::LogPriority::kWarning, "results_dir: %s", st.message());
    });

  // Modbus TCP.
  const fw::JobConfig* first = nullptr;
  for (const fw::JobConfig& j : config.jobs)
    if (j.id == set.job) first = &j;
  comms::ServerConfig mc;
  mc.unit_id = static_cast<std::uint8_t>(set.modbus_unit_id);
  mc.wrong_unit = set.modbus_refuse_wrong_unit ? comms::UnitIdPolicy::kRefuse : comms::UnitIdPolicy::kIgnore;
  mc.firmware_version = VersionNumber(SEAMHEAD_VERSION);
  comms::ActiveConfig active;
  active.word_order = set.modbus_word_order == 1 ? comms::WordOrder::kCDAB : comms::WordOrder::kABCD;
  active.job_id = static_cast<std::uint16_t>(set.job);
  active.near_mm = static_cast<float>(first->scan.near_mm);
  active.far_mm = static_cast<float>(first->scan.far_mm);
  auto modbus_map = std::make_unique<comms::ModbusServer>(mc, active);
  std::unique_ptr<comms::ModbusTcpServer> modbus_tcp;
  std::unique_ptr<fw::ModbusLink> modbus_link;
  if (set.modbus) {
    comms::ModbusTcpConfig tc;
    tc.bind = set.modbus_bind;
    tc.port = set.modbus_port;
    tc.max_clients = set.modbus_max_clients;
    tc.idle_timeout_ms = set.modbus_idle_timeout_ms;
    tc.byte_timeout_ms = set.modbus_byte_timeout_ms;
    tc.allow = set.modbus_allow;
    tc.thread_nice = set.modbus_thread_nice;
    modbus_tcp = std::make_unique<comms::ModbusTcpServer>(*modbus_map, tc);
    modbus_link = std::make_unique<fw::ModbusLink>(*modbus_map, modbus_tcp.get());
    (void)service.AddLink(modbus_link.get());
  }
  // CAN.
  std::unique_ptr<comms::CanLink> can;
  std::unique_ptr<fw::CanControllerLink> can_link;
  if (set.can) {
    comms::CanConfig cc;
    cc.node_id = static_cast<std::uint8_t>(set.can_node_id);
    cc.heartbeat_ms = set.can_heartbeat_ms;
    can = std::make_unique<comms::CanLink>(cc);
    if (Status s = can->Open(set.can_interface.c_str()); !s.ok()) return Fail(s.WithContext("can: "));
    can_link = std::make_unique<fw::CanControllerLink>(*can);
    (void)service.AddLink(can_link.get());
    fw::Log(fw::LogPriority::kNotice, "can: %s, node id %d, heartbeat every %d ms", set.can_interface.c_str(),
            set.can_node_id, set.can_heartbeat_ms);
  }
  std::unique_ptr<fw::DigitalInputLink> line_link;
  // The operator page.
  std::unique_ptr<fw::WebServer> web;
  if (set.web) {
    fw::WebConfig wc;
    wc.bind = set.web_bind;
    wc.port = set.web_port;
    wc.token = set.web_token;
    wc.www_dir = set.web_www_dir;
    wc.three_dir = set.web_three_dir;
    wc.max_connections = set.web_max_connections;
    wc.max_request_bytes = set.web_max_request_bytes;
    wc.image_scale = set.web_image_scale;
    wc.cloud_step = set.web_cloud_step;
    wc.thread_nice = set.web_thread_nice;
    wc.source = source;
    web = std::make_unique<fw::WebServer>(
        wc, [&service](const comms::Command& c) { return service.Submit(comms::CommandSource::kHost, c); });
    if (Status s = web->Configure(width, height); !s.ok()) return Fail(s);
    (void)service.AddLink(&web->link());
  }

  if (Status s = service.Start(static_cast<std::uint16_t>(set.job)); !s.ok()) return Fail(s);
  if (auto* lt = dynamic_cast<LinuxScanTarget*>(target.get())) scan_request = lt->scan_request();
  if (scan_request) {  // the line exists once the target is configured
    line_link = std::make_unique<fw::DigitalInputLink>(*scan_request);
    (void)service.AddLink(line_link.get());
    line_link->Start();
    fw::Log(fw::LogPriority::kNotice, "scan-request line: a rising edge triggers a scan%s",
            sc.control == comms::CommandSource::kDigitalIo ? "" : " (refused: control is not gpio)");
  }
  if (modbus_tcp) {
    if (Status s = modbus_tcp->Start(); !s.ok()) {
      service.Stop();
      return Fail(s);
    }
    fw::Log(fw::LogPriority::kNotice, "modbus: listening on %s:%d (unit id %d, at most %d clients%s)",
            set.modbus_bind.c_str(), modbus_tcp->port(), set.modbus_unit_id, set.modbus_max_clients,
            set.modbus_allow.empty() ? "" : ", allow-list");
  }
  if (web) {
    if (Status s = web->Start(); !s.ok()) {
      service.Stop();
      if (modbus_tcp) modbus_tcp->Stop();
      return Fail(s);
    }
    fw::Log(fw::LogPriority::kNotice, "web: the operator page on http://%s:%d/ (commands %s)", set.web_bind.c_str(),
            web->port(), set.web_token.empty() ? "off: no web.token" : "with the token");
  }
  fw::NotifySystemd("READY=1\nSTATUS=ready");

  const std::uint64_t wd_us = fw::SystemdWatchdogUs();
  const long tick_ms = wd_us ? static_cast<long>(std::max<std::uint64_t>(wd_us / 2000, 50)) : 1000;
  bool stalled = false;
  for (;;) {
    timespec ts{tick_ms / 1000, (tick_ms % 1000) * 1000000};
    const int sig = sigtimedwait(&signals, nullptr, &ts);
    if (sig < 0) {
      if (wd_us && service.healthy()) fw::NotifySystemd("WATCHDOG=1");
      continue;
    }
    if (sig == SIGUSR1) {
      if (!sim_target) {
        fw::Log(fw::LogPriority::kWarning, "SIGUSR1: camera stall injection needs the sim backend");
        continue;
      }
      stalled = !stalled;
      sim_target->head().SetStalled(stalled);
      fw::Log(fw::LogPriority::kWarning, "SIGUSR1: simulated cameras %s", stalled ? "stalled (deliver nothing)" : "resumed");
      continue;
    }
    fw::Log(fw::LogPriority::kNotice, "%s: stopping (%s the scan in progress)", strsignal(sig),
            set.abort_on_stop ? "aborting" : "finishing");
    break;
  }
  fw::NotifySystemd("STOPPING=1");
  service.Stop();
  if (line_link) line_link->Stop();
  if (modbus_tcp) modbus_tcp->Stop();
  if (web) web->Stop();
  if (can) can->Stop();
  const comms::HeadStatus st = service.status();
  fw::Log(fw::LogPriority::kNotice, "stopped: %u scans completed, %u failed, %u aborted, %u faults", st.scans_completed,
          st.scans_failed, st.scans_aborted, st.fault_count);
  (void)target->engine().Stop();
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  std::string config_path, out, sim_scene;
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
    } else if (!std::strcmp(a, "--sim")) {
      if (!value(&sim_scene)) return Usage("--sim needs a scene file");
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
  if (!once && !out.empty()) return Usage("--out goes with --once");
  Result<fw::HeadConfig> config = fw::LoadHeadConfig(config_path);
  if (!config.ok()) return Fail(config.status());
  if (!sim_scene.empty()) {
    // The simulated head looking at this scene, whatever backend the file names.
    if (config->sim_rig.empty()) {
      const std::size_t slash = config_path.rfind('/');
      config->sim_rig = (slash == std::string::npos ? std::string(".") : config_path.substr(0, slash)) + "/rig.yaml";
    }
    if (config->backend != fw::HeadConfig::Backend::kSim) config->calibration_is_rig_truth = true;
    config->backend = fw::HeadConfig::Backend::kSim;
    config->sim_scene = sim_scene;
  }
  if (probe) return Probe(*config);
  return once ? RunOnce(*config, out) : RunService(*config);
}
