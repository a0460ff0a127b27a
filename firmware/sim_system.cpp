#include "firmware/sim_system.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <vector>

#include "firmware/rectification.h"

namespace seamhead::fw {

Status SimSystem::Configure(const sim::RigConfig& rig, const sim::Scene& scene, const ScanConfig& config,
                            const StereoCalibration* calib) {
  config_ = config;
  SH_TRY(head_->Configure(rig, scene));
  head_->SetExecutor(&pool_);
  const StereoCalibration c = calib ? *calib : TrueCalibration(rig);
  SH_ASSIGN_OR_RETURN(const Rectification rect, ComputeRectification(c, config.rectify_alpha));
  const FramePlan plan =
      MakeFramePlan(SawtoothFrameCount(config.patterns), config.capture_uniform, config.capture_dark);
  return engine_.Configure(c, rect, config, plan, head_->camera(), head_->projector(),
                           head_->camera_trigger(), &pool_);
}

DepthReport SimSystem::Evaluate(Image<float>* error_map) const {
  DepthReport rep;
  const Rectification& rect = engine_.rectification();
  const ImageView<const float> disp = engine_.disparity();
  const Eigen::Matrix3d back = rect.R1.transpose() * rect.P1.leftCols<3>().inverse();
  const int w = disp.width, h = disp.height;
  std::vector<double> err;
  if (error_map) {
    error_map->Allocate(w, h);
    error_map->Fill(std::nanf(""));
  }
  err.reserve(static_cast<std::size_t>(w) * h);
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      const bool has = IsValidDisparity(disp.row(y)[x]);
      bool truth = false;
      double z_true = 0;
      if (engine_.remap(0).Covered(x, y)) {
        const sim::SimHead::Truth t = head_->TraceLeftRay(back * Eigen::Vector3d(x, y, 1));
        if (t.hit && t.lit && t.seen_by_right) {
          const Eigen::Vector3d pr = rect.R1 * t.point_left;  // rectified left frame
          const Eigen::Vector3d xr = rect.P2 * pr.homogeneous();
          const double u = xr.x() / xr.z();
          truth = u >= 0 && u <= w - 1;
          z_true = pr.z();
        }
      }
      if (!truth) {
        rep.outside_truth += has;
        continue;
      }
      ++rep.truth_pixels;
      if (!has) continue;
      ++rep.matched_pixels;
      const Eigen::Vector4d q = rect.Q * Eigen::Vector4d(x, y, disp.row(y)[x], 1.0);
      const double e = q.z() / q.w() - z_true;
      rep.mean_signed_mm += e;
      if (error_map) error_map->view().at(x, y) = static_cast<float>(e);
      err.push_back(std::abs(e));
    }
  }
  if (rep.truth_pixels > 0) rep.valid_fraction = static_cast<double>(rep.matched_pixels) / rep.truth_pixels;
  if (!err.empty()) {
    double s = 0, s2 = 0;
    int bad = 0;
    for (double e : err) {
      s += e;
      s2 += e * e;
      bad += e > 1.0;
      rep.max_abs_mm = std::max(rep.max_abs_mm, e);
    }
    rep.mean_abs_mm = s / err.size();
    rep.mean_signed_mm /= err.size();
    rep.rms_mm = std::sqrt(s2 / err.size());
    rep.bad_1mm_fraction = static_cast<double>(bad) / err.size();
    const std::size_t k = static_cast<std::size_t>(0.95 * (err.size() - 1));
    std::nth_element(err.begin(), err.begin() + k, err.end());
    rep.p95_mm = err[k];
  }
  return rep;
}

std::string DepthReportJson(const DepthReport& r) {
  char buf[512];
  std::snprintf(buf, sizeof buf,
                "  \"depth\": {\"mean_abs_mm\": %.5f, \"mean_signed_mm\": %.5f, \"rms_mm\": %.5f, "
                "\"p95_mm\": %.5f, \"max_abs_mm\": %.4f, "
                "\"valid_fraction\": %.5f, \"bad_1mm_fraction\": %.6f, \"truth_pixels\": %d, "
                "\"matched_pixels\": %d, \"outside_truth_points\": %d}",
                r.mean_abs_mm, r.mean_signed_mm, r.rms_mm, r.p95_mm, r.max_abs_mm, r.valid_fraction,
                r.bad_1mm_fraction, r.truth_pixels, r.matched_pixels, r.outside_truth);
  return buf;
}

}  // namespace seamhead::fw
