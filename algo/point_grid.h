// Organized point grid: the triangulated points laid out on the rectified left image grid, one
// (x, y, z) float triple per pixel, row-major, robot frame, mm; NaN (any coordinate not finite)
// where the pixel has no point. A view only: it owns nothing.
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <cstddef>

#include "algo/core/status.h"
#include "algo/triangulate.h"

namespace seamhead {

struct PointGrid {
  const float* xyz = nullptr;  // width * height * 3 floats
  int width = 0;
  int height = 0;

  const float* at(int x, int y) const { return xyz + 3 * (static_cast<std::ptrdiff_t>(y) * width + x); }
  bool valid(int x, int y) const {
    const float* p = at(x, y);
    return std::isfinite(p[0]) && std::isfinite(p[1]) && std::isfinite(p[2]);
  }
  Eigen::Vector3f point(int x, int y) const { return Eigen::Vector3f(at(x, y)); }
  Eigen::Vector3d point_d(int x, int y) const { return point(x, y).cast<double>(); }
  bool empty() const { return xyz == nullptr || width <= 0 || height <= 0; }
};

// Scatters a triangulated PointBuffer (its `pixel` indices are required) into a width x height grid
// `xyz` of width * height * 3 floats, NaN where no point. No allocation.
Status ScatterToGrid(const PointBuffer& points, int width, int height, float* xyz);

}  // namespace seamhead
