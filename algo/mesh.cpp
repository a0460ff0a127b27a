#include "algo/mesh.h"

#include <cmath>

namespace seamhead {
Status ValidateMeshConfig(const MeshConfig& c) {
  if (c.step < 1 || c.step > 64)
    return Status::Error(Code::kOutOfRange, "mesh.step %d outside [1, 64]", c.step);
  if (!(c.max_jump_mm > 0.0f) || !std::isfinite(c.max_jump_mm))
    return Status::Error(Code::kOutOfRange, "mesh.max_jump_mm %g must be > 0", c.max_jump_mm);
  if (c.has_viewpoint && !c.viewpoint_mm.allFinite())
    return Status::Error(Code::kOutOfRange, "mesh.viewpoint_mm is not finite");
  return Status::Ok();
}

Status GridMesher::Configure(int width, int height) {
  if (width < 2 || height < 2)
    return Status::Error(Code::kInvalidArgument, "mesh: size %dx%d", width, height);
  width_ = width;
  height_ = height;
  const std::size_t n = static_cast<std::size_t>(width) * height;
  const std::size_t f = 2 * static_cast<std::size_t>(width - 1) * (height - 1);
  vertex_ = std::make_unique<float[]>(3 * n);
  pixel_ = std::make_unique<std::int32_t[]>(n);
  index_ = std::make_unique<std::int32_t[]>(n);
  face_ = std::make_unique<std::int32_t[]>(3 * f);
  range_ = std::make_unique<float[]>(n);
  vertices_ = faces_ = 0;
  return Status::Ok();
}

Status GridMesher::Build(const PointGrid& grid, const MeshConfig& config) {
  if (!index_) return Status::Error(Code::kFailedPrecondition, "mesh: not configured");
  SH_TRY(ValidateMeshConfig(config));
  if (grid.empty() || grid.width != width_ || grid.height != height_)
    return Status::Error(Code::kInvalidArgument, "mesh: grid is %dx%d, configured %dx%d", grid.width,
                         grid.height, width_, height_);
  const int w = width_, h = height_, s = config.step;
  vertices_ = faces_ = 0;
  // One pass over the sampled points: validity (index -2 invalid, -1 valid and unused) and, with a
  // viewpoint, each point's range from it.
  const bool view = config.has_viewpoint;
  for (int y = 0; y < h; y += s)
    for (int x = 0; x < w; x += s) {
      const std::size_t g = static_cast<std::size_t>(y) * w + x;
      index_[g] = grid.valid(x, y) ? -1 : -2;
      if (view && index_[g] == -1) range_[g] = (grid.point(x, y) - config.viewpoint_mm).norm();
    }
  const float max_jump = config.max_jump_mm, max_jump2 = max_jump * max_jump;
  auto jump = [&](std::int32_t a, std::int32_t b) {
    if (view) return std::fabs(range_[a] - range_[b]) > max_jump;
    return (Eigen::Vector3f(grid.xyz + 3 * static_cast<std::size_t>(a)) -
            Eigen::Vector3f(grid.xyz + 3 * static_cast<std::size_t>(b)))
               .squaredNorm() > max_jump2;
  };
  auto dist2 = [&](std::int32_t a, std::int32_t b) {
    return (Eigen::Vector3f(grid.xyz + 3 * static_cast<std::size_t>(a)) -
            Eigen::Vector3f(grid.xyz + 3 * static_cast<std::size_t>(b)))
        .squaredNorm();
  };
  auto vertex = [&](std::int32_t g) {
    if (index_[g] < 0) {
      const float* p = grid.xyz + 3 * static_cast<std::size_t>(g);
      float* v = vertex_.get() + 3 * static_cast<std::size_t>(vertices_);
      v[0] = p[0];
      v[1] = p[1];
      v[2] = p[2];
      pixel_[vertices_] = g;
      index_[g] = vertices_++;
    }
    return index_[g];
  };
  auto face = [&](std::int32_t a, std::int32_t b, std::int32_t c) {
    std::int32_t* f = face_.get() + 3 * static_cast<std::size_t>(faces_++);
    f[0] = a;
    f[1] = b;
    f[2] = c;
  };
  for (int y = 0; y + s < h; y += s) {
    for (int x = 0; x + s < w; x += s) {
      const std::int32_t g00 = y * w + x, g10 = g00 + s, g01 = g00 + s * w, g11 = g01 + s;
      if (index_[g00] == -2 || index_[g10] == -2 || index_[g01] == -2 || index_[g11] == -2) continue;
      if (jump(g00, g10) || jump(g00, g01) || jump(g10, g11) || jump(g01, g11)) continue;
      // Split along the shorter diagonal: g10-g01 ("anti") or g00-g11 ("main").
      const bool anti = dist2(g10, g01) <= dist2(g00, g11);
      if (anti ? jump(g10, g01) : jump(g00, g11)) continue;
      const std::int32_t i00 = vertex(g00), i10 = vertex(g10), i01 = vertex(g01), i11 = vertex(g11);
      if (anti) {
        face(i00, i01, i10);
        face(i10, i01, i11);
      } else {
        face(i00, i01, i11);
        face(i00, i11, i10);
      }
    }
  }
  return Status::Ok();
}

}  // namespace seamhead
