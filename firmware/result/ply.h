// Binary little-endian PLY files of what a scan measured: the point cloud
// (float x y z in mm, robot frame; uchar red green blue = intensity).
// Written by the head (`seamhead-head --out`) and the host tools alike.
#pragma once

#include <string>

#include "algo/core/status.h"
#include "algo/triangulate.h"

namespace seamhead::fw {

Status WritePly(const std::string& path, const PointBuffer& points);

}  // namespace seamhead::fw
