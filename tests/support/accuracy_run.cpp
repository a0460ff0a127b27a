#include "accuracy_run.h"

#include <chrono>
#include <memory>
#include <vector>

#include <opencv2/core.hpp>

#include "firmware/targets/sim/sim_target.h"
#include "zncc_oracle.h"

namespace seamhead::test {

fw::ScanConfig MatcherFiguresConfig(fw::ScanConfig c) {
  c.smoothing.enabled = false;
  c.mesh_enabled = false;
  c.workpiece_enabled = false;
  c.seams_enabled = false;
  c.keep_raw_frames = true;
  return c;
}

Result<AccuracyRun> RunAccuracy(const sim::RigConfig& rig, const sim::Scene& scene, const fw::ScanConfig& config,
                                bool keep_rectified) {
  auto target = std::make_unique<fw::SimTarget>();
  SH_TRY(target->Configure(rig, scene, config));
  fw::ScanEngine& engine = target->engine();
  AccuracyRun run;
  SH_TRY(engine.Scan(&run.scan));
  run.truth = tools::SurfaceTruth::Trace(*target);
  const ImageView<const float> disp = engine.disparity();
  run.ours.Allocate(disp.width, disp.height);
  for (int y = 0; y < disp.height; ++y)
    for (int x = 0; x < disp.width; ++x) run.ours.view().at(x, y) = disp.row(y)[x];
  const ImageView<const std::uint8_t> why = engine.rejections();
  run.rejections.Allocate(why.width, why.height);
  for (int y = 0; y < why.height; ++y)
    for (int x = 0; x < why.width; ++x) run.rejections.view().at(x, y) = why.row(y)[x];

  std::vector<cv::Mat> left, right;
  for (int i = 0; i < engine.plan().count; ++i) {
    if (engine.plan().frames[i].what != hal::Illumination::kPattern) continue;
    for (int cam = 0; cam < 2; ++cam) {
      const Gray8 f = engine.raw(i, cam);
      const cv::Mat m(f.height, f.width, CV_8UC1, const_cast<std::uint8_t*>(f.data), f.stride);
      (cam == 0 ? left : right).push_back(m.clone());
      if (keep_rectified) {
        const Gray8 r = engine.rectified(i, cam);
        run.rectified[cam].push_back(
            cv::Mat(r.height, r.width, CV_8UC1, const_cast<std::uint8_t*>(r.data), r.stride).clone());
      }
    }
  }
  OracleConfig oc;
  oc.min_disparity = engine.matcher_config().min_disparity;
  oc.num_disparities = engine.matcher_config().num_disparities;
  const auto t0 = std::chrono::steady_clock::now();
  run.oracle = OracleMatch(left, right, engine.calibration(), engine.rectification(), oc);
  run.oracle_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();

  run.ours_all = tools::EvaluateSurfaces(run.truth, run.ours.view());
  run.oracle_all = tools::EvaluateSurfaces(run.truth, run.oracle.view());
  const Image<std::uint8_t> both = tools::BothValid(run.ours.view(), run.oracle.view());
  run.ours_common = tools::EvaluateSurfaces(run.truth, run.ours.view(), both.view());
  run.oracle_common = tools::EvaluateSurfaces(run.truth, run.oracle.view(), both.view());
  return run;
}

}  // namespace seamhead::test
