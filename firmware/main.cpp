// seamhead command line: scan (simulated head), replay (saved capture).
#include <cstdio>
#include <algorithm>
#include <cstdlib>
#include <cstring>
#include <string>

#include "firmware/calibrate.h"
#include "firmware/handeye.h"
#include "firmware/registration.h"
#include "firmware/sim_calib.h"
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
    "  seamhead calibrate (--pairs <dir> | --list <file>) --board <cols>x<rows> --square <mm> --out <calib.yaml>\n"
    "                     [--truth <calib.yaml>]   (compare with a known calibration)\n"
    "  seamhead sim-calib --out <dir> [--rig <rig.yaml>] [--poses 20] [--board 9x6 --square 30]\n"
    "  seamhead register --points <file.csv> --calib <calib.yaml> --out <calib.yaml>\n"
    "  seamhead sim-chain --calib <calib.yaml> --out <dir> [--rig <rig.yaml>]\n"
    "  seamhead handeye --poses <stations.yaml> --calib <calib.yaml> --out <calib.yaml>\n"
    "  seamhead sim-handeye --calib <calib.yaml> --out <dir> [--rig <rig.yaml>]\n"
    "  scan options for a head on the robot: --flange x,y,z,qw,qx,qy,qz (flange pose in the robot base, mm)\n"
    "defaults: --rig " SEAMHEAD_CONFIG_DIR "/rig.yaml, --config " SEAMHEAD_CONFIG_DIR "/scan.yaml\n";

struct Options {
  std::string command, scene, out, rig = SEAMHEAD_CONFIG_DIR "/rig.yaml",
                                   config = SEAMHEAD_CONFIG_DIR "/scan.yaml", calib, save_capture, capture, pairs, list, board, square, truth, poses, points, flange;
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
    if (Status s = fw::ApplyFlangePose(*flange, &calib, &*rig); !s.ok()) return Fail(s.WithContext("%s: ", o.calib.c_str()));
  }
  const bool use_calib = !o.calib.empty() || !o.flange.empty();
  fw::SimSystem sys;
  std::fprintf(stderr, "[seamhead] configuring simulated head (tracing the scene, building tables)...\n");
  if (Status s = sys.Configure(*rig, *scene, *config, use_calib ? &calib : nullptr); !s.ok()) return Fail(s);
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

int RunCalibrate(const Options& o) {
  char* end = nullptr;
  const double square = std::strtod(o.square.c_str(), &end);
  if (o.square.empty() || *end != '\0') return Usage("calibrate needs --square <mm>");
  Result<fw::BoardSpec> board = fw::ParseBoard(o.board, square);
  if (!board.ok()) return Fail(board.status());
  Result<std::vector<fw::ImagePair>> pairs = o.pairs.empty() ? fw::PairsFromList(o.list) : fw::PairsFromDirectory(o.pairs);
  if (!pairs.ok()) return Fail(pairs.status());
  std::fprintf(stderr, "[calibrate] %zu pairs, board %dx%d inner corners, %.3f mm squares\n", pairs->size(),
               board->cols, board->rows, board->square_mm);
  Result<fw::CalibrationResult> r = fw::CalibrateStereo(*pairs, *board);
  if (!r.ok()) return Fail(r.status());
  fw::PrintCalibrationReport(*r);
  if (!o.truth.empty()) {
    Result<StereoCalibration> truth = fw::LoadCalibration(o.truth);
    if (!truth.ok()) return Fail(truth.status());
    r->calib.robot_from_cam = truth->robot_from_cam;  // the mounting is not part of a stereo calibration
    const fw::CalibrationErrors e = fw::CompareCalibration(r->calib, *truth);
    std::fprintf(stderr,
                 "[calibrate] against %s: focal %.4f %%, principal point %.3f px, baseline %.4f mm, "
                 "translation %.4f mm, rotation %.5f deg\n",
                 o.truth.c_str(), e.focal_percent, e.principal_px, e.baseline_mm, e.translation_mm, e.rotation_deg);
  }
  if (Status s = fw::SaveCalibrationResult(o.out, *r); !s.ok()) return Fail(s);
  std::fprintf(stderr, "[calibrate] wrote %s\n", o.out.c_str());
  return 0;
}

int RunSimCalib(const Options& o) {
  Result<sim::RigConfig> rig = fw::LoadRig(o.rig);
  if (!rig.ok()) return Fail(rig.status());
  fw::SimCalibOptions opt;
  if (!o.poses.empty()) opt.poses = std::atoi(o.poses.c_str());
  if (!o.board.empty()) {
    Result<fw::BoardSpec> b = fw::ParseBoard(o.board, o.square.empty() ? 30.0 : std::atof(o.square.c_str()));
    if (!b.ok()) return Fail(b.status());
    opt.board = *b;
  }
  if (Status s = fw::RenderCalibrationImages(*rig, opt, o.out); !s.ok()) return Fail(s);
  std::fprintf(stderr, "[sim-calib] wrote %d pairs, truth.yaml and board_poses.yaml to %s\n", opt.poses, o.out.c_str());
  std::fprintf(stderr, "[sim-calib] next: seamhead calibrate --pairs %s --board %dx%d --square %g --truth %s/truth.yaml --out calib.yaml\n",
               o.out.c_str(), opt.board.cols, opt.board.rows, opt.board.square_mm, o.out.c_str());
  return 0;
}

void PrintAxisTable(const char* what, const fw::AxisErrors& e) {
  std::fprintf(stderr, "[%s] per-axis over %d points (mm)      X       Y       Z\n", what, e.count);
  std::fprintf(stderr, "[%s]   mean |error|                 %7.3f %7.3f %7.3f\n", what, e.mean_abs.x(), e.mean_abs.y(),
               e.mean_abs.z());
  std::fprintf(stderr, "[%s]   max  |error|                 %7.3f %7.3f %7.3f\n", what, e.max_abs.x(), e.max_abs.y(),
               e.max_abs.z());
  std::fprintf(stderr, "[%s]   published stereo system: mean  0.26    0.18    0.74, max 0.42 0.40 2.15\n", what);
}

int RunRegister(const Options& o) {
  Result<StereoCalibration> calib = fw::LoadCalibration(o.calib);
  if (!calib.ok()) return Fail(calib.status());
  Result<std::vector<fw::PointPair>> pairs = fw::ReadPointPairs(o.points);
  if (!pairs.ok()) return Fail(pairs.status());
  Result<fw::Registration> reg = fw::RegisterPoints(*pairs);
  if (!reg.ok()) return Fail(reg.status().WithContext("%s: ", o.points.c_str()));
  for (int line : reg->rejected_lines)
    std::fprintf(stderr, "[register] rejected %s:%d (residual above the outlier threshold)\n", o.points.c_str(), line);
  std::fprintf(stderr, "[register] %zu pairs, %zu kept, fit rms %.3f mm\n", pairs->size(),
               pairs->size() - reg->rejected_lines.size(), reg->rms_mm);
  PrintAxisTable("register", reg->held_out);
  const double worst = reg->held_out.max_abs.maxCoeff();
  std::fprintf(stderr, "[register] verdict: %s\n",
               worst < 0.5 && reg->rejected_lines.empty() ? "good"
               : worst < 1.0                              ? "marginal: check the rejected points or add more spread-out points"
                                                          : "redo: held-out errors above 1 mm");
  calib->robot_from_cam = reg->robot_from_cam.matrix();
  if (Status s = fw::SaveCalibration(o.out, *calib, nullptr); !s.ok()) return Fail(s);
  std::fprintf(stderr, "[register] wrote T_robot_cam to %s\n", o.out.c_str());
  return 0;
}

int RunSimChain(const Options& o) {
  Result<sim::RigConfig> rig = fw::LoadRig(o.rig);
  if (!rig.ok()) return Fail(rig.status());
  Result<StereoCalibration> calib = fw::LoadCalibration(o.calib);
  if (!calib.ok()) return Fail(calib.status());
  Result<fw::ScanConfig> config = fw::LoadScanConfig(o.config);
  if (!config.ok()) return Fail(config.status());
  fw::ChainOptions options;
  options.scan = *config;
  Result<fw::ChainResult> r = fw::RunRegistrationChain(*rig, *calib, options, o.out);
  if (!r.ok()) return Fail(r.status());
  std::fprintf(stderr, "[sim-chain] registration from %s/points.csv: rms %.3f mm, %zu rejected\n", o.out.c_str(),
               r->registration.rms_mm, r->registration.rejected_lines.size());
  PrintAxisTable("sim-chain registration held-out", r->registration.held_out);
  PrintAxisTable("sim-chain targets, triangulated corners", r->targets);
  PrintAxisTable("sim-chain targets, located in scans", r->scan_targets);
  calib->robot_from_cam = r->registration.robot_from_cam.matrix();
  if (Status s = fw::SaveCalibration(o.out + "/calib.yaml", *calib, nullptr); !s.ok()) return Fail(s);
  std::FILE* f = std::fopen((o.out + "/chain.json").c_str(), "w");
  if (f) {
    const fw::AxisErrors& e = r->targets;
    std::fprintf(f, "{\"targets\": %d, \"mean_abs_mm\": [%.5f, %.5f, %.5f], \"max_abs_mm\": [%.5f, %.5f, %.5f], "
                    "\"registration_rms_mm\": %.5f}\n",
                 r->target_count, e.mean_abs.x(), e.mean_abs.y(), e.mean_abs.z(), e.max_abs.x(), e.max_abs.y(),
                 e.max_abs.z(), r->registration.rms_mm);
    std::fclose(f);
  }
  return 0;
}

void PrintHandEye(const fw::HandEyeResult& r) {
  for (const auto& d : r.dropped) std::fprintf(stderr, "[handeye] dropped %s\n", d.c_str());
  for (const auto& [name, rms] : r.residual_mm)
    std::fprintf(stderr, "[handeye]   %-10s board spread %.4f mm%s\n", name.c_str(), rms, name == r.method ? "  <- kept" : "");
  const Eigen::Vector3d t = r.flange_from_cam.translation();
  const Eigen::Quaterniond q(r.flange_from_cam.linear());
  std::fprintf(stderr, "[handeye] %d stations; T_flange_cam: t = [%.3f %.3f %.3f] mm, q(wxyz) = [%.6f %.6f %.6f %.6f]\n",
               r.stations_used, t.x(), t.y(), t.z(), q.w(), q.x(), q.y(), q.z());
  const double best = r.residual_mm.empty() ? 0 : std::min_element(r.residual_mm.begin(), r.residual_mm.end(),
      [](const auto& a, const auto& b) { return a.second < b.second; })->second;
  std::fprintf(stderr, "[handeye] verdict: %s\n", r.stations_used < 8 ? "marginal: use 10 or more stations with varied orientations"
                                                   : best < 0.3 ? "good" : best < 1.0 ? "marginal: board spread above 0.3 mm"
                                                   : "redo: board spread above 1 mm (check the pose convention)");
}

int RunHandEye(const Options& o) {
  Result<StereoCalibration> calib = fw::LoadCalibration(o.calib);
  if (!calib.ok()) return Fail(calib.status());
  Result<fw::HandEyeInput> in = fw::LoadStations(o.poses);
  if (!in.ok()) return Fail(in.status());
  Result<fw::HandEyeResult> r = fw::SolveHandEye(*in, *calib);
  if (!r.ok()) return Fail(r.status());
  PrintHandEye(*r);
  calib->has_flange_from_cam = true;
  calib->flange_from_cam = r->flange_from_cam.matrix();
  if (Status s = fw::SaveCalibration(o.out, *calib, nullptr); !s.ok()) return Fail(s);
  std::fprintf(stderr, "[handeye] wrote T_flange_cam to %s\n", o.out.c_str());
  return 0;
}

int RunSimHandEye(const Options& o) {
  Result<sim::RigConfig> rig = fw::LoadRig(o.rig);
  if (!rig.ok()) return Fail(rig.status());
  Result<StereoCalibration> calib = fw::LoadCalibration(o.calib);
  if (!calib.ok()) return Fail(calib.status());
  Result<fw::HandEyeSimResult> r = fw::RunHandEyeSimulation(*rig, *calib, fw::HandEyeSimOptions{}, o.out);
  if (!r.ok()) return Fail(r.status());
  PrintHandEye(r->solve);
  std::fprintf(stderr, "[sim-handeye] T_flange_cam against the truth: %.3f mm, %.4f deg\n", r->translation_error_mm,
               r->rotation_error_deg);
  PrintAxisTable("sim-handeye targets", r->targets);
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
    else if (a == "--pairs") ok = value(&o.pairs);
    else if (a == "--list") ok = value(&o.list);
    else if (a == "--board") ok = value(&o.board);
    else if (a == "--square") ok = value(&o.square);
    else if (a == "--truth") ok = value(&o.truth);
    else if (a == "--poses") ok = value(&o.poses);
    else if (a == "--points") ok = value(&o.points);
    else if (a == "--flange") ok = value(&o.flange);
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
  if (o.command == "handeye") {
    if (o.poses.empty() || o.calib.empty() || o.out.empty()) return Usage("handeye needs --poses, --calib and --out");
    return RunHandEye(o);
  }
  if (o.command == "sim-handeye") {
    if (o.calib.empty() || o.out.empty()) return Usage("sim-handeye needs --calib and --out");
    return RunSimHandEye(o);
  }
  if (o.command == "register") {
    if (o.points.empty() || o.calib.empty() || o.out.empty()) return Usage("register needs --points, --calib and --out");
    return RunRegister(o);
  }
  if (o.command == "sim-chain") {
    if (o.calib.empty() || o.out.empty()) return Usage("sim-chain needs --calib and --out");
    return RunSimChain(o);
  }
  if (o.command == "sim-calib") {
    if (o.out.empty()) return Usage("sim-calib needs --out <dir>");
    return RunSimCalib(o);
  }
  if (o.command == "calibrate") {
    if (o.pairs.empty() == o.list.empty()) return Usage("calibrate needs one of --pairs <dir> or --list <file>");
    if (o.board.empty()) return Usage("calibrate needs --board <cols>x<rows>");
    if (o.out.empty()) return Usage("calibrate needs --out <calib.yaml>");
    return RunCalibrate(o);
  }
  return Usage(("unknown command '" + o.command + "'").c_str());
}
