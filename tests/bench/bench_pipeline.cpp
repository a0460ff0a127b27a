// Benchmark: our rectification against cv::remap, and our SSSD over 8 frame
// pairs against cv::StereoBM / cv::StereoSGBM on one pair; 1280x1024, 128
// disparities, the same simulated frames for all. Prints medians and ratios.
//
//   build/bin/bench_pipeline [repetitions]
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <vector>

#include "firmware/config/config_files.h"
#include "firmware/targets/sim/sim_files.h"
#include "firmware/targets/sim/sim_target.h"
#include "firmware/engine/thread_pool.h"
#include "tools/cv_image.h"

using namespace seamhead;
using tools::AsMat;

namespace {

template <typename F>
double MedianMs(int reps, F&& f) {
  std::vector<double> t;
  for (int i = 0; i < reps; ++i) {
    const auto t0 = std::chrono::steady_clock::now();
    f();
    t.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
  }
  std::sort(t.begin(), t.end());
  return t[t.size() / 2];
}

}  // namespace

int main(int argc, char** argv) {
  const int reps = argc > 1 ? std::max(1, std::atoi(argv[1])) : 5;
  const std::string src = SEAMHEAD_CONFIG_DIR;
  auto rig = fw::LoadRig(src + "/rig.yaml");
  auto scene = fw::LoadScene(src + "/scenes/plate.yaml");
  auto config = fw::LoadScanConfig(src + "/scan.yaml");
  if (!rig.ok() || !scene.ok() || !config.ok()) {
    std::fprintf(stderr, "bench: cannot load config\n");
    return 1;
  }
  config->patterns.levels = 4;  // 8 pattern frames
  fw::ScanConfig cfg = *config;
  cfg.keep_raw_frames = true;   // the benchmark rectifies raw frames itself
  cfg.smoothing.enabled = true;  // time every stage, the optional smoothing included
  fw::SimTarget sys;
  if (Status s = sys.Configure(*rig, *scene, cfg); !s.ok()) {
    std::fprintf(stderr, "bench: %s\n", s.message());
    return 1;
  }
  fw::ScanReport report;
  if (Status s = sys.engine().Scan(&report); !s.ok()) {
    std::fprintf(stderr, "bench: %s\n", s.message());
    return 1;
  }
  fw::ScanEngine& e = sys.engine();
  const int w = e.calibration().width, h = e.calibration().height;
  std::printf("seamhead benchmark: %dx%d, %d pattern pairs, %d repetitions (median), OpenCV %s, %d threads\n",
              w, h, e.plan().patterns(), reps, CV_VERSION, cv::getNumThreads());

  // --- Rectification: the same float maps for both.
  cv::Mat mx(h, w, CV_32FC1), my(h, w, CV_32FC1), m1, m2;
  const Rectification& rect = e.rectification();
  ComputeRectifyMap(e.calibration().left, rect.R1, rect.P1.leftCols<3>(), {mx.ptr<float>(), w, h, w},
                    {my.ptr<float>(), w, h, w});
  cv::convertMaps(mx, my, m1, m2, CV_16SC2);
  RemapTable table;
  (void)table.Build({mx.ptr<float>(), w, h, w}, {my.ptr<float>(), w, h, w}, w, h);
  const cv::Mat raw = AsMat(e.raw(0, 0));
  cv::Mat out(h, w, CV_8UC1), ref;
  const double t_ours_remap = MedianMs(reps * 4, [&] {
    (void)table.Apply(e.raw(0, 0), {out.ptr<std::uint8_t>(), w, h, w});
  });
  const int threads = cv::getNumThreads();
  cv::setNumThreads(1);
  const double t_cv_remap1 = MedianMs(reps * 4, [&] { cv::remap(raw, ref, m1, m2, cv::INTER_LINEAR); });
  cv::setNumThreads(threads);
  const double t_cv_remap = MedianMs(reps * 4, [&] { cv::remap(raw, ref, m1, m2, cv::INTER_LINEAR); });

  // --- Matching: 128 disparities over the plate's range.
  SssdConfig mc = e.matcher_config();
  mc.num_disparities = 128;
  mc.min_disparity = std::max(0, mc.min_disparity - 1);
  SssdMatcher matcher;
  (void)matcher.Configure(w, h, e.plan().patterns(), mc);
  std::vector<Gray8> lv, rv;
  for (int i = 0; i < e.plan().count; ++i)
    if (e.plan().frames[i].what == hal::Illumination::kPattern) {
      lv.push_back(e.rectified(i, 0));
      rv.push_back(e.rectified(i, 1));
    }
  Image<float> disp;
  disp.Allocate(w, h);
  MatchStats st;
  const double t_sssd = MedianMs(reps, [&] { (void)matcher.Match(lv, rv, disp.view(), &st); });
  fw::ThreadPool pool(threads);
  SssdMatcher matcher_mt;
  (void)matcher_mt.Configure(w, h, e.plan().patterns(), mc, 4 * pool.concurrency());
  const double t_sssd_mt = MedianMs(reps, [&] { (void)matcher_mt.Match(lv, rv, disp.view(), &st, &pool); });

  // OpenCV block matchers on one pair (the uniform frame would be untextured;
  // use the first pattern pair). Disparities shifted into OpenCV's >= 0 range.
  const cv::Mat L = AsMat(lv[0]), R = AsMat(rv[0]);
  cv::Mat Rs;
  const cv::Mat shift = (cv::Mat_<double>(2, 3) << 1, 0, mc.min_disparity, 0, 1, 0);
  cv::warpAffine(R, Rs, shift, R.size());  // right moved so that d - min_disparity >= 0
  cv::Mat dbm, dsgbm;
  auto bm = cv::StereoBM::create(128, 15);
  cv::setNumThreads(1);
  const double t_bm1 = MedianMs(reps, [&] { bm->compute(L, Rs, dbm); });
  cv::setNumThreads(threads);
  const double t_bm = MedianMs(reps, [&] { bm->compute(L, Rs, dbm); });
  auto sgbm =
      cv::StereoSGBM::create(0, 128, 5, 8 * 25, 32 * 25, 1, 0, 10, 100, 2, cv::StereoSGBM::MODE_SGBM_3WAY);
  const double t_sgbm = MedianMs(std::max(1, reps / 2), [&] { sgbm->compute(L, Rs, dsgbm); });

  std::printf("\n%-44s %10s %10s\n", "stage", "ms", "ratio");
  std::printf("%-44s %10.2f %10s\n", "rectify: seamhead fixed-point LUT (1 thread)", t_ours_remap, "1.00");
  std::printf("%-44s %10.2f %10.2f\n", "rectify: cv::remap CV_16SC2 (1 thread)", t_cv_remap1,
              t_cv_remap1 / t_ours_remap);
  std::printf("%-44s %10.2f %10.2f\n", "rectify: cv::remap CV_16SC2 (all threads)", t_cv_remap,
              t_cv_remap / t_ours_remap);
  std::printf("%-44s %10.2f %10s\n", "match: seamhead SSSD, 8 pairs, 5x5 (1 thread)", t_sssd, "1.00");
  std::printf("%-44s %10.2f %10.2f\n", "match: seamhead SSSD, 8 pairs, 5x5 (all)", t_sssd_mt,
              t_sssd / t_sssd_mt);
  std::printf("%-44s %10.2f %10.2f\n", "match: cv::StereoBM 15x15, 1 pair (1 thread)", t_bm1, t_bm1 / t_sssd);
  std::printf("%-44s %10.2f %10.2f\n", "match: cv::StereoBM 15x15, 1 pair (all)", t_bm, t_bm / t_sssd_mt);
  std::printf("%-44s %10.2f %10.2f\n", "match: cv::StereoSGBM 3-way, 1 pair (all)", t_sgbm,
              t_sgbm / t_sssd_mt);
  std::printf(
      "\nratio = OpenCV time / seamhead time at the same thread count (above 1: seamhead is faster);\n"
      "the SSSD (all) row gives its own speed-up over 1 thread. The SSSD disparity search spans %d..%d.\n",
      mc.min_disparity, mc.min_disparity + mc.num_disparities - 1);
  std::printf(
      "full scan stages (ms): capture(sim render) %.1f, rectify %.1f (%d frames x 2), match %.1f, filter "
      "%.1f, smooth %.1f, triangulate %.1f, mesh %.1f, segment %.1f, fit %.1f\n",
      report.ms.capture, report.ms.rectify, e.plan().count, report.ms.match, report.ms.filter, report.ms.smooth,
      report.ms.triangulate, report.ms.mesh, report.ms.segment, report.ms.fit);

  // --- Seam stages on the S-seam scene: our bottom-hat and Canny against OpenCV's on the same uniformly lit
  // image (the same structuring element and thresholds), then the whole seam detector and the scan's stages.
  auto seam_scene = fw::LoadScene(src + "/scenes/s_seam.yaml");
  fw::SimTarget seam_sys;
  fw::ScanConfig seam_cfg = *config;
  if (!seam_scene.ok() || !seam_sys.Configure(*rig, *seam_scene, seam_cfg).ok()) {
    std::fprintf(stderr, "bench: cannot configure the s_seam scene\n");
    return 1;
  }
  fw::ScanReport seam_report;
  if (Status s = seam_sys.engine().Scan(&seam_report); !s.ok()) {
    std::fprintf(stderr, "bench: %s\n", s.message());
    return 1;
  }
  fw::ScanEngine& se = seam_sys.engine();
  const Gray8 uniform = se.rectified(se.plan().Find(hal::Illumination::kUniform), 0);
  const SeamFeatureConfig& fc = seam_cfg.seams.features;
  Morphology morph;
  CannyDetector canny;
  (void)morph.Configure(w, h);
  (void)canny.Configure(w, h);
  Image<std::uint8_t> bh, edges;
  bh.Allocate(w, h);
  edges.Allocate(w, h);
  const double t_bh = MedianMs(reps * 2, [&] { (void)morph.BottomHat(uniform, fc.bottom_hat, bh.view()); });
  const double t_canny = MedianMs(reps * 2, [&] { (void)canny.Detect(bh.view(), fc.canny, edges.view()); });
  const cv::Mat U = AsMat(uniform);
  const cv::Mat kernel = cv::getStructuringElement(cv::MORPH_RECT, cv::Size(fc.bottom_hat.width, fc.bottom_hat.height));
  cv::Mat cv_bh, cv_edges;
  cv::setNumThreads(1);
  const double t_cv_bh1 = MedianMs(reps * 2, [&] { cv::morphologyEx(U, cv_bh, cv::MORPH_BLACKHAT, kernel); });
  const double t_cv_canny1 = MedianMs(reps * 2, [&] { cv::Canny(cv_bh, cv_edges, fc.canny.low, fc.canny.high); });
  cv::setNumThreads(threads);
  SeamDetector2D detector;
  SeamPieces2D pieces;
  (void)detector.Configure(w, h, fc);
  (void)pieces.Configure();
  const double t_detect = MedianMs(reps * 2, [&] { (void)detector.Detect(uniform, &pieces); });
  std::printf("\n%-44s %10s %10s\n", "seam stage (s_seam uniform image)", "ms", "ratio");
  std::printf("%-44s %10.2f %10s\n", "bottom-hat 15x15: seamhead (1 thread)", t_bh, "1.00");
  std::printf("%-44s %10.2f %10.2f\n", "bottom-hat 15x15: cv::morphologyEx (1 thread)", t_cv_bh1, t_cv_bh1 / t_bh);
  std::printf("%-44s %10.2f %10s\n", "Canny: seamhead (1 thread)", t_canny, "1.00");
  std::printf("%-44s %10.2f %10.2f\n", "Canny: cv::Canny (1 thread)", t_cv_canny1, t_cv_canny1 / t_canny);
  std::printf("%-44s %10.2f %10s\n", "seam detector, one image (1 thread)", t_detect, "-");
  std::printf("scan seam stages (ms): seam_detect %.1f (both images), seam_match %.1f, seam_path %.1f; %zu seams\n",
              seam_report.ms.seam_detect, seam_report.ms.seam_match, seam_report.ms.seam_path,
              se.pipeline().seams().seams().size());
  return 0;
}
