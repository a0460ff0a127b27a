// Binary little-endian PLY files of what a scan measured: the point cloud
// (float x y z in mm, robot frame; uchar red green blue = intensity).
// Written by the head (`seamhead-head --out`) and the host tools alike.
#pragma once

#include <string>

#include "algo/core/status.h"
#include "algo/mesh.h"
#include "algo/triangulate.h"

namespace seamhead::fw {

Status WritePly(const std::string& path, const PointBuffer& points);

// The triangle mesh: float x y z vertices (mm, robot frame) and faces as
// uchar count + int32 vertex indices (the PLY "vertex_indices" list every
// reader knows).
Status WriteMeshPly(const std::string& path, const GridMesher& mesh);
// The same files' bytes (the operator page serves them).
std::string PlyBytes(const PointBuffer& points);
std::string MeshPlyBytes(const GridMesher& mesh);

}  // namespace seamhead::fw
