// seamhead calibrate / sim-calib / register / sim-chain / handeye / sim-handeye.
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>

#include "tools/calibrate.h"
#include "tools/cli/cli.h"
#include "firmware/config/config_files.h"
#include "firmware/targets/sim/sim_files.h"
#include "tools/calibration_files.h"
#include "tools/handeye.h"
#include "tools/registration.h"
#include "tools/sim_calib.h"

namespace seamhead::cli {
namespace {

void PrintAxisTable(const char* what, const tools::AxisErrors& e) {
  std::fprintf(stderr, "[%s] per-axis over %d points (mm)      X       Y       Z\n", what, e.count);
  std::fprintf(stderr, "[%s]   mean |error|                 %7.3f %7.3f %7.3f\n", what, e.mean_abs.x(),
               e.mean_abs.y(), e.mean_abs.z());
  std::fprintf(stderr, "[%s]   max  |error|                 %7.3f %7.3f %7.3f\n", what, e.max_abs.x(),
               e.max_abs.y(), e.max_abs.z());
  std::fprintf(stderr, "[%s]   published stereo system: mean  0.26    0.18    0.74, max 0.42 0.40 2.15\n",
               what);
}

void PrintHandEye(const tools::HandEyeResult& r) {
  for (const auto& d : r.dropped) std::fprintf(stderr, "[handeye] dropped %s\n", d.c_str());
  for (const auto& [name, rms] : r.residual_mm)
    std::fprintf(stderr, "[handeye]   %-10s board spread %.4f mm%s\n", name.c_str(), rms,
                 name == r.method ? "  <- kept" : "");
  const Eigen::Vector3d t = r.flange_from_cam.translation();
  const Eigen::Quaterniond q(r.flange_from_cam.linear());
  std::fprintf(
      stderr,
      "[handeye] %d stations; T_flange_cam: t = [%.3f %.3f %.3f] mm, q(wxyz) = [%.6f %.6f %.6f %.6f]\n",
      r.stations_used, t.x(), t.y(), t.z(), q.w(), q.x(), q.y(), q.z());
  const double best =
      r.residual_mm.empty()
          ? 0
          : std::min_element(r.residual_mm.begin(), r.residual_mm.end(), [](const auto& a, const auto& b) {
              return a.second < b.second;
            })->second;
  std::fprintf(stderr, "[handeye] verdict: %s\n",
               r.stations_used < 8 ? "marginal: use 10 or more stations with varied orientations"
               : best < 0.3        ? "good"
               : best < 1.0        ? "marginal: board spread above 0.3 mm"
                                   : "redo: board spread above 1 mm (check the pose convention)");
}

// Rewrites calib.yaml with a new transform, keeping the calibrate step's
// `calibration_report` section of the input file (it describes the same
// intrinsics and extrinsics, which do not change).
Status SaveUpdatedCalibration(const std::string& in, const std::string& out, const StereoCalibration& c) {
  std::string report;
  {
    std::ifstream f(in);
    std::stringstream ss;
    ss << f.rdbuf();
    const std::string text = ss.str();
    const auto pos = text.find("\ncalibration_report:");
    if (pos != std::string::npos) report = text.substr(pos + 1);
  }
  SH_TRY(tools::SaveCalibration(out, c, nullptr));
  if (report.empty()) return Status::Ok();
  std::ofstream f(out, std::ios::app);
  f << report;
  return f ? Status::Ok() : Status::Error(Code::kDataLoss, "%s: write failed", out.c_str());
}

}  // namespace

int RunCalibrate(const Options& o) {
  char* end = nullptr;
  const double square = std::strtod(o.square.c_str(), &end);
  if (o.square.empty() || *end != '\0') return Usage("calibrate needs --square <mm>");
  Result<tools::BoardSpec> board = tools::ParseBoard(o.board, square);
  if (!board.ok()) return Fail(board.status());
  Result<std::vector<tools::ImagePair>> pairs =
      o.pairs.empty() ? tools::PairsFromList(o.list) : tools::PairsFromDirectory(o.pairs);
  if (!pairs.ok()) return Fail(pairs.status());
  std::fprintf(stderr, "[calibrate] %zu pairs, board %dx%d inner corners, %.3f mm squares\n", pairs->size(),
               board->cols, board->rows, board->square_mm);
  Result<tools::CalibrationResult> r = tools::CalibrateStereo(*pairs, *board);
  if (!r.ok()) return Fail(r.status());
  tools::PrintCalibrationReport(*r);
  if (!o.truth.empty()) {
    Result<StereoCalibration> truth = fw::LoadCalibration(o.truth);
    if (!truth.ok()) return Fail(truth.status());
    r->calib.robot_from_cam = truth->robot_from_cam;  // the mounting is not part of a stereo calibration
    const tools::CalibrationErrors e = tools::CompareCalibration(r->calib, *truth);
    std::fprintf(stderr,
                 "[calibrate] against %s: focal %.4f %%, principal point %.3f px, baseline %.4f mm, "
                 "translation %.4f mm, rotation %.5f deg\n",
                 o.truth.c_str(), e.focal_percent, e.principal_px, e.baseline_mm, e.translation_mm,
                 e.rotation_deg);
  }
  if (Status s = tools::SaveCalibrationResult(o.out, *r); !s.ok()) return Fail(s);
  std::fprintf(stderr, "[calibrate] wrote %s\n", o.out.c_str());
  return 0;
}

int RunSimCalib(const Options& o) {
  Result<sim::RigConfig> rig = fw::LoadRig(o.rig);
  if (!rig.ok()) return Fail(rig.status());
  tools::SimCalibOptions opt;
  if (!o.poses.empty()) opt.poses = std::atoi(o.poses.c_str());
  if (!o.board.empty()) {
    Result<tools::BoardSpec> b = tools::ParseBoard(o.board, o.square.empty() ? 30.0 : std::atof(o.square.c_str()));
    if (!b.ok()) return Fail(b.status());
    opt.board = *b;
  }
  if (Status s = tools::RenderCalibrationImages(*rig, opt, o.out); !s.ok()) return Fail(s);
  std::fprintf(stderr, "[sim-calib] wrote %d pairs, truth.yaml and board_poses.yaml to %s\n", opt.poses,
               o.out.c_str());
  std::fprintf(stderr,
               "[sim-calib] next: seamhead calibrate --pairs %s --board %dx%d --square %g --truth "
               "%s/truth.yaml --out calib.yaml\n",
               o.out.c_str(), opt.board.cols, opt.board.rows, opt.board.square_mm, o.out.c_str());
  return 0;
}

int RunRegister(const Options& o) {
  Result<StereoCalibration> calib = fw::LoadCalibration(o.calib);
  if (!calib.ok()) return Fail(calib.status());
  Result<std::vector<tools::PointPair>> pairs = tools::ReadPointPairs(o.points);
  if (!pairs.ok()) return Fail(pairs.status());
  Result<tools::Registration> reg = tools::RegisterPoints(*pairs);
  if (!reg.ok()) return Fail(reg.status().WithContext("%s: ", o.points.c_str()));
  for (int line : reg->rejected_lines)
    std::fprintf(stderr, "[register] rejected %s:%d (residual above the outlier threshold)\n",
                 o.points.c_str(), line);
  std::fprintf(stderr, "[register] %zu pairs, %zu kept, fit rms %.3f mm\n", pairs->size(),
               pairs->size() - reg->rejected_lines.size(), reg->rms_mm);
  PrintAxisTable("register", reg->held_out);
  const double worst = reg->held_out.max_abs.maxCoeff();
  std::fprintf(stderr, "[register] verdict: %s\n",
               worst < 0.5 && reg->rejected_lines.empty() ? "good"
               : worst < 1.0 ? "marginal: check the rejected points or add more spread-out points"
                             : "redo: held-out errors above 1 mm");
  calib->robot_from_cam = reg->robot_from_cam.matrix();
  if (Status s = SaveUpdatedCalibration(o.calib, o.out, *calib); !s.ok()) return Fail(s);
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
  tools::ChainOptions options;
  options.scan = *config;
  Result<tools::ChainResult> r = tools::RunRegistrationChain(*rig, *calib, options, o.out);
  if (!r.ok()) return Fail(r.status());
  std::fprintf(stderr, "[sim-chain] registration from %s/points.csv: rms %.3f mm, %zu rejected\n",
               o.out.c_str(), r->registration.rms_mm, r->registration.rejected_lines.size());
  PrintAxisTable("sim-chain registration held-out", r->registration.held_out);
  PrintAxisTable("sim-chain targets, triangulated corners", r->targets);
  PrintAxisTable("sim-chain targets, located in scans", r->scan_targets);
  calib->robot_from_cam = r->registration.robot_from_cam.matrix();
  if (Status s = tools::SaveCalibration(o.out + "/calib.yaml", *calib, nullptr); !s.ok()) return Fail(s);
  std::FILE* f = std::fopen((o.out + "/chain.json").c_str(), "w");
  if (f) {
    // targets: corners triangulated from the uniform pairs; scan_targets: the
    // same kind of corners located in full spacetime scans (robot frame, mm).
    const tools::AxisErrors& e = r->targets;
    const tools::AxisErrors& s = r->scan_targets;
    std::fprintf(f,
                 "{\"targets\": %d, \"mean_abs_mm\": [%.5f, %.5f, %.5f], \"max_abs_mm\": [%.5f, %.5f, %.5f], "
                 "\"registration_rms_mm\": %.5f, \"scan_targets\": %d, \"scan_mean_abs_mm\": [%.5f, %.5f, %.5f], "
                 "\"scan_max_abs_mm\": [%.5f, %.5f, %.5f]}\n",
                 r->target_count, e.mean_abs.x(), e.mean_abs.y(), e.mean_abs.z(), e.max_abs.x(),
                 e.max_abs.y(), e.max_abs.z(), r->registration.rms_mm, r->scan_target_count, s.mean_abs.x(),
                 s.mean_abs.y(), s.mean_abs.z(), s.max_abs.x(), s.max_abs.y(), s.max_abs.z());
    std::fclose(f);
  }
  return 0;
}

int RunHandEye(const Options& o) {
  Result<StereoCalibration> calib = fw::LoadCalibration(o.calib);
  if (!calib.ok()) return Fail(calib.status());
  Result<tools::HandEyeInput> in = tools::LoadStations(o.poses);
  if (!in.ok()) return Fail(in.status());
  Result<tools::HandEyeResult> r = tools::SolveHandEye(*in, *calib);
  if (!r.ok()) return Fail(r.status());
  PrintHandEye(*r);
  calib->has_flange_from_cam = true;
  calib->flange_from_cam = r->flange_from_cam.matrix();
  if (Status s = SaveUpdatedCalibration(o.calib, o.out, *calib); !s.ok()) return Fail(s);
  std::fprintf(stderr, "[handeye] wrote T_flange_cam to %s\n", o.out.c_str());
  return 0;
}

int RunSimHandEye(const Options& o) {
  Result<sim::RigConfig> rig = fw::LoadRig(o.rig);
  if (!rig.ok()) return Fail(rig.status());
  Result<StereoCalibration> calib = fw::LoadCalibration(o.calib);
  if (!calib.ok()) return Fail(calib.status());
  Result<tools::HandEyeSimResult> r = tools::RunHandEyeSimulation(*rig, *calib, tools::HandEyeSimOptions{}, o.out);
  if (!r.ok()) return Fail(r.status());
  PrintHandEye(r->solve);
  std::fprintf(stderr, "[sim-handeye] T_flange_cam against the truth: %.3f mm, %.4f deg\n",
               r->translation_error_mm, r->rotation_error_deg);
  PrintAxisTable("sim-handeye targets", r->targets);
  return 0;
}

}  // namespace seamhead::cli
