// A published result with known contents for the Modbus tests and the fuzz target: two primitives
// (a plane, a cylinder) and `points` path points whose y is -scan_id (a torn read shows as mixed ids).
#pragma once

#include <cstdint>

#include "comms/head_link.h"

namespace seamhead::test {

inline void FillResult(comms::ResultData* d, std::uint32_t scan_id, int points) {
  using namespace comms;
  d->scan_id = scan_id;
  d->status = ResultStatus::kOk;
  d->valid_points = 100000 + scan_id;
  d->total_ms = 812.4;
  d->depth_min_mm = 530.5f;
  d->depth_max_mm = 690.25f;
  d->depth_mean_mm = 601.125f;
  d->valid_fraction = 0.8765f;
  d->seam_count = 1;
  d->primitive_count = 2;
  d->primitives[0].type = PrimitiveType::kPlane;
  d->primitives[0].region = 3;
  d->primitives[0].inliers = 5000;
  d->primitives[0].rms_mm = 0.05f;
  d->primitives[0].params = {0, 0, 1, 10, 20, 600, 200, 100, 0, 0};
  d->primitives[1].type = PrimitiveType::kCylinder;
  d->primitives[1].params = {1, 0, 0, 0, 0, 650, 40, 300, 0, 0};
  d->path_point_count = points;
  for (int i = 0; i < points; ++i) {
    PathPointData& p = d->points[i];
    p.x_mm = static_cast<float>(i) + 0.5f;
    p.y_mm = -static_cast<float>(scan_id);
    p.z_mm = 600;
    p.tangent[0] = 0.6f, p.tangent[1] = -0.8f, p.tangent[2] = 0;
    p.normal[2] = 1;
    p.gap_mm = i % 2 ? 1.23f : __builtin_nanf("");
    p.mismatch_mm = -0.47f;
    p.quality = 0.9f;
    p.seam = 0;
    p.seam_type = 1;
  }
}

}  // namespace seamhead::test
