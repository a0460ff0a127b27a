// Triangle mesh of an organized point grid (robot frame, mm). The grid is sampled every `step`
// pixels; each cell of 2x2 samples whose four corners are valid gives two triangles, split along
// its shorter 3-D diagonal, unless one of its four sides or that diagonal spans a depth jump above
// max_jump_mm. The jump between two points p, q is | |p - v| - |q - v| | for the viewpoint v (the
// camera centre in the robot frame) when one is given, else |p - q|. Only grid points used by a face
// become vertices. Faces are wound like (x,y) -> (x,y+s) -> (x+s,y) in the image, so their
// right-hand normals point toward the camera. No allocation after Configure().
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <memory>

#include "algo/core/status.h"
#include "algo/point_grid.h"

namespace seamhead {

struct MeshConfig {
  int step = 1;              // [1, 64] grid decimation
  float max_jump_mm = 2.0f;  // > 0
  bool has_viewpoint = false;
  Eigen::Vector3f viewpoint_mm = Eigen::Vector3f::Zero();
};

Status ValidateMeshConfig(const MeshConfig& config);

class GridMesher {
 public:
  // Capacity for step 1: width*height vertices, 2*(width-1)*(height-1) faces.
  Status Configure(int width, int height);
  Status Build(const PointGrid& grid, const MeshConfig& config);

  int vertex_count() const { return vertices_; }
  int face_count() const { return faces_; }
  const float* vertices() const { return vertex_.get(); }             // 3 floats per vertex, mm
  const std::int32_t* faces() const { return face_.get(); }           // 3 vertex indices per face
  const std::int32_t* vertex_pixels() const { return pixel_.get(); }  // y*width + x of each vertex

 private:
  int width_ = 0, height_ = 0, vertices_ = 0, faces_ = 0;
  std::unique_ptr<float[]> vertex_, range_;  // range_: distance from the viewpoint per grid point
  std::unique_ptr<std::int32_t[]> face_, pixel_, index_;  // index_: grid point -> vertex, -1 none, -2 invalid
};

}  // namespace seamhead
