// seamhead scan / replay.
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <string>

#include "algo/geometry.h"
#include "firmware/config/config_files.h"
#include "firmware/config/seam_file.h"
#include "firmware/result/ply.h"
#include "firmware/result/result_json.h"
#include "firmware/targets/sim/sim_files.h"
#include "firmware/targets/sim/sim_target.h"
#include "tools/capture_dir.h"
#include "tools/cli/cli.h"
#include "tools/image_files.h"
#include "tools/replay_target.h"
#include "tools/sim_eval.h"

namespace seamhead::cli {
namespace {

void Progress(void*, const char* stage, double ms) {
  std::fprintf(stderr, "[seamhead] %-12s %9.1f ms\n", stage, ms);
}

// cloud.ply, disparity.png, result.json (+ `extra` members).
Status WriteOutputs(const Options& o, const fw::ScanReport& r, const fw::ScanEngine& engine,
                    const std::string& source) {
  SH_TRY(tools::MakeDirectory(o.out));
  const int offset = tools::DisparityPngOffset(engine.matcher_config());
  SH_TRY(tools::WriteDisparityPng(o.out + "/disparity.png", engine.disparity(), offset));
  SH_TRY(tools::WriteRejectionImage(o.out + "/rejected.png", engine.rejections(), engine.disparity()));
  SH_TRY(fw::WritePly(o.out + "/cloud.ply", engine.points()));
  if (engine.config().mesh_enabled) SH_TRY(fw::WriteMeshPly(o.out + "/mesh.ply", engine.pipeline().mesh()));
  if (!engine.pipeline().labels().empty())
    SH_TRY(tools::WriteLabelImage(o.out + "/segments.png", engine.pipeline().labels()));
  SH_TRY(fw::WriteSeamFiles(o.out, engine.pipeline().seams()));
  const int uniform = engine.plan().Find(hal::Illumination::kUniform);
  if (uniform >= 0)
    SH_TRY(tools::WriteSeamOverlay(o.out + "/seams.png", engine.rectified(uniform, 0), engine.pipeline().seams(),
                                   engine.rectification().P1, engine.robot_from_rect()));
  fw::Json j = fw::ResultJson(r, engine, source);
  j["disparity_png"] = {{"scale", 16}, {"offset_px", offset}};
  return fw::WriteJsonFile(o.out + "/result.json", j);
}

void PrintSummary(const Options& o, const fw::ScanReport& r, const fw::ScanEngine& engine) {
  std::fprintf(stderr, "[seamhead] scan %u: %d frames, %d valid points, total %.1f ms\n", r.scan_id, r.frames,
               r.valid_points, r.ms.total);
  const SeamSet& seams = engine.pipeline().seams();
  for (std::size_t i = 0; i < seams.seams().size(); ++i) {
    const Seam& s = seams.seams()[i];
    std::fprintf(stderr, "[seamhead] seam %zu: %s, %.1f mm, %d path points, quality %.2f\n", i,
                 SeamTypeName(s.type), s.length_mm, s.count, s.quality);
  }
  if (r.fit_up.checked)
    std::fprintf(stderr,
                 "[seamhead] fit-up vs taught seam: %s%s%s, offset [%.3f %.3f %.3f] mm, %.3f deg, max deviation "
                 "%.3f mm\n",
                 r.fit_up.go ? "GO" : "NO-GO", r.fit_up.go ? "" : ": ", r.fit_up.reason,
                 r.fit_up.offset.translation_mm.x(), r.fit_up.offset.translation_mm.y(),
                 r.fit_up.offset.translation_mm.z(), r.fit_up.offset.rotation_deg, r.fit_up.offset.max_deviation_mm);
  else if (engine.config().fit_up.taught_points > 0)
    std::fprintf(stderr, "[seamhead] fit-up: NO-GO: %s\n", r.fit_up.reason);
  std::fprintf(stderr,
               "[seamhead] wrote %s/{cloud.ply, mesh.ply, disparity.png, rejected.png, segments.png, seams.png, seam_*.csv, "
               "result.json}\n",
               o.out.c_str());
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
  config->keep_raw_frames = !o.save_capture.empty();
  StereoCalibration calib = sim::TrueCalibration(*rig);
  if (!o.calib.empty()) {
    Result<StereoCalibration> c = fw::LoadCalibration(o.calib);
    if (!c.ok()) return Fail(c.status());
    calib = *c;
  }
  if (!o.flange.empty()) {
    // The head rides on the robot: the simulated robot holds the flange there,
    // and points reach the base frame through T_flange_cam.
    Result<Eigen::Isometry3d> flange = ParseFlangePose(o.flange.c_str());
    if (!flange.ok()) return Fail(flange.status().WithContext("--flange: "));
    if (o.calib.empty()) {  // the true hand-eye of the simulated rig
      calib.has_flange_from_cam = true;
      calib.flange_from_cam = (rig->flange_from_head * rig->head_from_left).matrix();
    }
    if (Status s = ApplyFlangePose(*flange, &calib); !s.ok()) return Fail(s.WithContext("%s: ", o.calib.c_str()));
    rig->robot_from_head = *flange * rig->flange_from_head;
  }
  auto target = std::make_unique<fw::SimTarget>();
  std::fprintf(stderr, "[seamhead] configuring simulated head (tracing the scene, building tables)...\n");
  if (Status s = target->Configure(*rig, *scene, *config, &calib); !s.ok()) return Fail(s);
  fw::ScanEngine& engine = target->engine();
  const SssdConfig& m = engine.matcher_config();
  std::fprintf(stderr, "[seamhead] %d frames per scan, disparities %d..%d, window %dx%d\n", engine.plan().count,
               m.min_disparity, m.min_disparity + m.num_disparities - 1, 2 * m.window_radius + 1,
               2 * m.window_radius + 1);
  engine.SetProgress(Progress, nullptr);
  fw::ScanReport report;
  if (Status s = engine.Scan(&report); !s.ok()) return Fail(s);
  Image<float> error_map;
  const tools::DepthReport depth = tools::EvaluateDepth(*target, &error_map);
  if (Status s = WriteOutputs(o, report, engine, "sim:" + o.scene); !s.ok()) return Fail(s);
  fw::Json rep;
  rep["scene"] = o.scene;
  rep["depth"] = tools::DepthReportJson(depth);
  const tools::PrimitiveReport prim = tools::EvaluatePrimitives(*target);
  rep["primitives"] = prim.surfaces;
  rep["vertices"] = prim.vertices;
  const tools::SeamReport seams = tools::EvaluateSeams(*target, engine.pipeline().seams());
  rep["seams"] = seams.seams;
  rep["measured_seams"] = seams.measured_seams;
  rep["false_seams"] = seams.false_seams;
  rep["unassigned_seam_points"] = seams.unassigned_points;
  if (Status s = fw::WriteJsonFile(o.out + "/report.json", rep); !s.ok()) return Fail(s);
  if (Status s = tools::WriteErrorMap(o.out + "/depth_error.png", error_map.view(), 1.0); !s.ok()) return Fail(s);
  if (std::getenv("SEAMHEAD_DUMP_ERROR"))
    (void)tools::WriteFloatImage(o.out + "/depth_error.f32", error_map.view());
  if (!o.save_capture.empty()) {
    if (Status s = tools::SaveCapture(o.save_capture, engine, target->config().near_mm, target->config().far_mm);
        !s.ok())
      return Fail(s);
    std::fprintf(stderr, "[seamhead] capture saved to %s (replay with: seamhead replay %s --out <dir>)\n",
                 o.save_capture.c_str(), o.save_capture.c_str());
  }
  PrintSummary(o, report, engine);
  for (const fw::Json& t : seams.seams) {
    if (t["points"].get<int>() == 0) {
      std::fprintf(stderr, "[seamhead] true %s seam %d: not found\n", t["type"].get<std::string>().c_str(),
                   t["index"].get<int>());
      continue;
    }
    std::fprintf(stderr,
                 "[seamhead] true %s seam %d vs measured: mean %.3f mm, max %.3f mm, coverage %.3f, tangent "
                 "%.2f deg mean\n",
                 t["type"].get<std::string>().c_str(), t["index"].get<int>(), t["mean_dist_mm"].get<double>(),
                 t["max_dist_mm"].get<double>(), t["coverage"].is_number() ? t["coverage"].get<double>() : 0.0,
                 t["tangent_error_deg"]["mean"].get<double>());
  }
  if (seams.false_seams > 0) std::fprintf(stderr, "[seamhead] %d measured seams match no true seam\n", seams.false_seams);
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
  auto target = std::make_unique<tools::ReplayTarget>();
  if (Status s = target->Configure(o.capture, *config); !s.ok()) return Fail(s);
  target->engine().SetProgress(Progress, nullptr);
  fw::ScanReport report;
  if (Status s = target->engine().Scan(&report); !s.ok()) return Fail(s);
  if (Status s = WriteOutputs(o, report, target->engine(), "replay:" + o.capture); !s.ok()) return Fail(s);
  PrintSummary(o, report, target->engine());
  return 0;
}

}  // namespace seamhead::cli
