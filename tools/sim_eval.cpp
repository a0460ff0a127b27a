#include "tools/sim_eval.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <vector>

namespace seamhead::tools {

DepthReport EvaluateDepth(const fw::SimTarget& target, Image<float>* error_map) {
  const fw::ScanEngine& engine = target.engine();
  const sim::SimHead& head = target.head();
  DepthReport rep;
  const Rectification& rect = engine.rectification();
  const ImageView<const float> disp = engine.disparity();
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
      if (engine.remap(0).Covered(x, y)) {
        const sim::SimHead::Truth t = head.TraceLeftRay(back * Eigen::Vector3d(x, y, 1));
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

fw::Json DepthReportJson(const DepthReport& r) {
  return {{"mean_abs_mm", r.mean_abs_mm},       {"mean_signed_mm", r.mean_signed_mm},
          {"rms_mm", r.rms_mm},                 {"p95_mm", r.p95_mm},
          {"max_abs_mm", r.max_abs_mm},         {"valid_fraction", r.valid_fraction},
          {"bad_1mm_fraction", r.bad_1mm_fraction}, {"truth_pixels", r.truth_pixels},
          {"matched_pixels", r.matched_pixels}, {"outside_truth_points", r.outside_truth}};
}

}  // namespace seamhead::tools
