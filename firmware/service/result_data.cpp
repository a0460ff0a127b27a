#include "firmware/service/result_data.h"

#include <algorithm>
#include <cmath>

#include "firmware/engine/depth_summary.h"

namespace seamhead::fw {

void FillResultData(const ScanReport& r, const ScanEngine& engine, comms::ResultData* out) {
  comms::ResultData& d = *out;
  d.scan_id = r.scan_id;
  d.valid_points = static_cast<std::uint32_t>(std::max(0, r.valid_points));
  d.total_ms = r.ms.total;
  const DepthSummary depth = SummarizeDepth(engine.disparity(), engine.rectification().Q);
  d.depth_min_mm = static_cast<float>(depth.min_mm);
  d.depth_max_mm = static_cast<float>(depth.max_mm);
  d.depth_mean_mm = static_cast<float>(depth.mean_mm);
  d.valid_fraction = static_cast<float>(depth.valid_fraction);
  d.fit_up_checked = r.fit_up.checked;
  d.fit_up_go = r.fit_up.go;

  const std::span<const Primitive> prims = engine.primitives();
  d.primitive_count = static_cast<int>(prims.size());
  for (int i = 0; i < comms::kMaxPrimitiveSlots; ++i) {
    comms::PrimitiveData& p = d.primitives[i];
    p = comms::PrimitiveData{};
    if (i >= static_cast<int>(prims.size())) continue;
    const Primitive& q = prims[i];
    p.region = static_cast<std::int16_t>(std::clamp(q.region, -1, 32767));
    p.inliers = static_cast<std::uint32_t>(std::max(0, q.inliers));
    p.rms_mm = static_cast<float>(q.rms_mm);
    auto put3 = [&](int at, const Eigen::Vector3d& v) {
      for (int k = 0; k < 3; ++k) p.params[at + k] = static_cast<float>(v[k]);
    };
    switch (q.type) {
      case Primitive::Type::kPlane:
        p.type = comms::PrimitiveType::kPlane;
        put3(0, q.normal);
        put3(3, q.point_mm);
        p.params[6] = static_cast<float>(q.has_extent ? q.extent_mm[0] : 0);
        p.params[7] = static_cast<float>(q.has_extent ? q.extent_mm[1] : 0);
        break;
      case Primitive::Type::kCylinder:
        p.type = comms::PrimitiveType::kCylinder;
        put3(0, q.axis_dir);
        put3(3, q.axis_point_mm);
        p.params[6] = static_cast<float>(q.radius_mm);
        p.params[7] = static_cast<float>(q.length_mm);
        break;
      case Primitive::Type::kQuadric:
        p.type = comms::PrimitiveType::kQuadric;
        for (int k = 0; k < comms::kPrimitiveParams; ++k) p.params[k] = static_cast<float>(q.quadric[k]);
        break;
    }
  }

  const SeamSet& seams = engine.pipeline().seams();
  d.seam_count = static_cast<int>(seams.seams().size());
  int n = 0, total = 0;
  for (int s = 0; s < d.seam_count; ++s) {
    const Seam& seam = seams.seams()[s];
    for (const SeamPathPoint& q : seams.points(seam)) {
      ++total;
      if (n >= comms::kMaxPathPoints) continue;
      comms::PathPointData& p = d.points[n++];
      p.x_mm = static_cast<float>(q.position_mm.x());
      p.y_mm = static_cast<float>(q.position_mm.y());
      p.z_mm = static_cast<float>(q.position_mm.z());
      for (int k = 0; k < 3; ++k) p.tangent[k] = static_cast<float>(q.tangent[k]);
      Eigen::Vector3d nrm = q.normal_a + q.normal_b;
      if (nrm.norm() > 1e-9) nrm.normalize(); else nrm.setZero();
      for (int k = 0; k < 3; ++k) p.normal[k] = static_cast<float>(nrm[k]);
      p.gap_mm = static_cast<float>(q.gap_mm);
      p.mismatch_mm = static_cast<float>(q.mismatch_mm);
      p.quality = q.quality;
      p.seam = static_cast<std::uint8_t>(s);
      p.seam_type = static_cast<std::uint8_t>(seam.type);
    }
  }
  d.path_point_count = total;
  if (!engine.config().seams_enabled)
    d.status = comms::ResultStatus::kOk;
  else
    d.status = d.seam_count > 0 ? comms::ResultStatus::kOk : comms::ResultStatus::kNoSeam;
}

}  // namespace seamhead::fw
