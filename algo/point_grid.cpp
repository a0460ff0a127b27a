#include "algo/point_grid.h"

#include <limits>

namespace seamhead {

Status ScatterToGrid(const PointBuffer& points, int width, int height, float* xyz) {
  if (!xyz || width <= 0 || height <= 0)
    return Status::Error(Code::kInvalidArgument, "point grid: no buffer or size %dx%d", width, height);
  if (points.count > 0 && (!points.xyz || !points.pixel))
    return Status::Error(Code::kInvalidArgument, "point grid: the point buffer has no pixel indices");
  const std::size_t n = static_cast<std::size_t>(width) * height;
  const float nan = std::numeric_limits<float>::quiet_NaN();
  for (std::size_t i = 0; i < 3 * n; ++i) xyz[i] = nan;
  for (int i = 0; i < points.count; ++i) {
    const std::int32_t p = points.pixel[i];
    if (p < 0 || static_cast<std::size_t>(p) >= n)
      return Status::Error(Code::kInvalidArgument, "point grid: point %d has pixel %d outside %dx%d", i, p,
                           width, height);
    for (int c = 0; c < 3; ++c) xyz[3 * static_cast<std::size_t>(p) + c] = points.xyz[3 * i + c];
  }
  return Status::Ok();
}

}  // namespace seamhead
