// accuracy_table: seamhead's matcher against the test oracle on simulated
// scenes, per true surface, as the markdown rows of docs/accuracy.md
// (scripts/accuracy-table runs it over every reference and hard scene).
//   accuracy_table --rig config/rig.yaml --config config/scan.yaml [--min-pixels N]
//                  scene.yaml [scene.yaml ...]
// Figures: RMS distance of the cloud points from the true surface, mean signed
// error, fraction of points more than 1 mm off, valid fraction of the lit
// pixels; "common": RMS of both on the pixels both keep, and its ratio.
#include <algorithm>
#include <array>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "accuracy_run.h"
#include "firmware/config/config_files.h"
#include "firmware/targets/sim/sim_files.h"
#include "tools/image_files.h"

using namespace seamhead;

namespace {

int Fail(const Status& s) {
  std::fprintf(stderr, "accuracy_table: %s\n", s.message());
  return 1;
}

std::string Name(const std::string& path) {
  std::string n = path.substr(path.find_last_of('/') + 1);
  return n.substr(0, n.find('.'));
}

}  // namespace

int main(int argc, char** argv) {
  std::string rig_path = "config/rig.yaml", config_path = "config/scan.yaml";
  int min_pixels = 2000;
  std::vector<std::string> scenes;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--rig" && i + 1 < argc) {
      rig_path = argv[++i];
    } else if (a == "--config" && i + 1 < argc) {
      config_path = argv[++i];
    } else if (a == "--min-pixels" && i + 1 < argc) {
      min_pixels = std::atoi(argv[++i]);
    } else if (!a.empty() && a[0] != '-') {
      scenes.push_back(a);
    } else {
      std::fprintf(stderr, "usage: accuracy_table [--rig R] [--config S] [--min-pixels N] scene.yaml...\n");
      return 2;
    }
  }
  Result<sim::RigConfig> rig = fw::LoadRig(rig_path);
  if (!rig.ok()) return Fail(rig.status());
  Result<fw::ScanConfig> config = fw::LoadScanConfig(config_path);
  if (!config.ok()) return Fail(config.status());
  const fw::ScanConfig scan = test::MatcherFiguresConfig(*config);
  for (const std::string& path : scenes) {
    Result<sim::Scene> scene = fw::LoadScene(path);
    if (!scene.ok()) return Fail(scene.status());
    std::fprintf(stderr, "[accuracy] %s (rig %s, config %s)...\n", path.c_str(), rig_path.c_str(),
                 config_path.c_str());
    Result<test::AccuracyRun> run = test::RunAccuracy(*rig, *scene, scan, std::getenv("SEAMHEAD_ACCURACY_DUMP") != nullptr);
    if (!run.ok()) return Fail(run.status().WithContext("%s: ", path.c_str()));
    const MatchStats& m = run->scan.match;
    std::fprintf(stderr,
                 "[accuracy] %s: seamhead match %.0f ms (valid %d, unlit %d, saturated %d, lr %d, edge %d, weak %d, "
                 "step %d, flagged %d, speckle %d; slanted %d, filled %d, plane window %d, noisy %d, partly clipped %d), oracle %.0f ms\n",
                 path.c_str(), run->scan.ms.match, m.valid, m.unlit, m.saturated, m.lr_rejected, m.edge_rejected,
                 m.weak_rejected, m.step_rejected, m.flagged_rejected, run->scan.speckle_removed, m.slanted, m.filled, m.plane_window, m.noisy_rejected, m.partly_clipped, run->oracle_ms);
    if (const char* dump = std::getenv("SEAMHEAD_ACCURACY_DUMP")) {  // for a closer look: raw float images
      const std::string base = std::string(dump) + "/" + Name(path);
      (void)tools::WriteFloatImage(base + "_ours.f32", run->ours.view());
      (void)tools::WriteFloatImage(base + "_oracle.f32", run->oracle.view());
      (void)tools::WriteFloatImage(base + "_ours_err.f32", tools::SurfaceErrorMap(run->truth, run->ours.view()).view());
      (void)tools::WriteFloatImage(base + "_oracle_err.f32",
                                   tools::SurfaceErrorMap(run->truth, run->oracle.view()).view());
      (void)tools::WriteFloatImage(base + "_truth.f32", tools::TrueDisparityMap(run->truth).view());
      for (std::size_t t = 0; t < run->rectified[0].size(); ++t)
        for (int cam = 0; cam < 2; ++cam) {
          const cv::Mat& m = run->rectified[cam][t];
          Image<float> f;
          f.Allocate(m.cols, m.rows);
          for (int y = 0; y < m.rows; ++y)
            for (int x = 0; x < m.cols; ++x) f.view().at(x, y) = m.at<std::uint8_t>(y, x);
          (void)tools::WriteFloatImage(base + "_rect" + std::to_string(cam) + "_" + std::to_string(t) + ".f32",
                                       f.view());
        }
    }
    const auto& surf = run->truth.surfaces();
    // Per surface: why seamhead has no disparity where the oracle has one
    // (Rejection codes; "speckle": the matcher measured it, the filter removed it).
    // With each count, how far off the oracle's points there are (the fraction more than 1 mm off).
    std::vector<std::array<int, kRejectionCount + 1>> lost(surf.size()), lost_bad(surf.size());
    for (auto& l : lost) l.fill(0);
    for (auto& l : lost_bad) l.fill(0);
    const Image<float> oracle_err = tools::SurfaceErrorMap(run->truth, run->oracle.view());
    for (int y = 0; y < run->ours.view().height; ++y)
      for (int x = 0; x < run->ours.view().width; ++x) {
        const int k = run->truth.SurfaceAt(x, y);
        if (k < 0 || IsValidDisparity(run->ours.view().at(x, y)) || !IsValidDisparity(run->oracle.view().at(x, y)))
          continue;
        const int why = run->rejections.view().at(x, y);
        const int i = why == 0 ? kRejectionCount : std::min(why, kRejectionCount - 1);
        ++lost[k][i];
        lost_bad[k][i] += !(std::abs(oracle_err.view().at(x, y)) <= 1.0f);
      }
    for (std::size_t k = 0; k < surf.size(); ++k) {
      if (surf[k].lit_pixels < min_pixels) continue;
      const tools::SurfaceAccuracy& o = run->ours_all.surfaces[k];
      const tools::SurfaceAccuracy& r = run->oracle_all.surfaces[k];
      const tools::SurfaceAccuracy& oc = run->ours_common.surfaces[k];
      const tools::SurfaceAccuracy& rc = run->oracle_common.surfaces[k];
      std::printf(
          "| %s | %s | %d | %.4f | %+.4f | %.5f | %.4f | %.4f | %+.4f | %.5f | %.4f | %.4f / %.4f | %.2f |\n",
          Name(path).c_str(), surf[k].name.c_str(), surf[k].lit_pixels, o.rms_mm, o.mean_signed_mm,
          o.bad_1mm_fraction, o.valid_fraction, r.rms_mm, r.mean_signed_mm, r.bad_1mm_fraction, r.valid_fraction,
          oc.rms_mm, rc.rms_mm, rc.rms_mm > 0 ? oc.rms_mm / rc.rms_mm : 0.0);
      std::fprintf(stderr, "  %s: ours mean|e| %.4f p95 %.4f max %.2f; oracle mean|e| %.4f p95 %.4f max %.2f\n",
                   surf[k].name.c_str(), o.mean_abs_mm, o.p95_mm, o.max_abs_mm, r.mean_abs_mm, r.p95_mm, r.max_abs_mm);
      std::fprintf(stderr, "  %s: pixels only the oracle keeps, why seamhead does not (oracle there >1 mm off):", surf[k].name.c_str());
      for (int i = 1; i <= kRejectionCount; ++i)
        if (lost[k][i] > 0)
          std::fprintf(stderr, " %s %d (%.0f%% >1 mm)",
                       i == kRejectionCount ? "speckle" : RejectionName(static_cast<Rejection>(i)), lost[k][i],
                       100.0 * lost_bad[k][i] / lost[k][i]);
      std::fprintf(stderr, "\n");
      std::fflush(stdout);
    }
  }
  return 0;
}
