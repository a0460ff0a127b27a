#include "algo/triangulate.h"

#include "algo/sssd.h"

namespace seamhead {

Status DisparityToPoints(ImageView<const float> disparity, Gray8 gray, const Eigen::Matrix4d& Q,
                         const Eigen::Matrix4d& out_from_rect, PointBuffer* out) {
  if (!out || !out->xyz) return Status::Error(Code::kInvalidArgument, "triangulate: no output buffer");
  if (!gray.empty() && (gray.width != disparity.width || gray.height != disparity.height))
    return Status::Error(Code::kInvalidArgument, "triangulate: intensity image size differs");
  const Eigen::Matrix4d M = out_from_rect * Q;
  out->count = 0;
  for (int y = 0; y < disparity.height; ++y) {
    const float* d = disparity.row(y);
    for (int x = 0; x < disparity.width; ++x) {
      if (!IsValidDisparity(d[x])) continue;
      const Eigen::Vector4d h = M * Eigen::Vector4d(x, y, d[x], 1.0);
      if (h.w() == 0.0) continue;
      if (out->count >= out->capacity)
        return Status::Error(Code::kResourceExhausted, "triangulate: more than %d points", out->capacity);
      const int i = out->count++;
      out->xyz[3 * i + 0] = static_cast<float>(h.x() / h.w());
      out->xyz[3 * i + 1] = static_cast<float>(h.y() / h.w());
      out->xyz[3 * i + 2] = static_cast<float>(h.z() / h.w());
      if (out->gray) out->gray[i] = gray.empty() ? 128 : gray.row(y)[x];
      if (out->pixel) out->pixel[i] = y * disparity.width + x;
    }
  }
  return Status::Ok();
}

}  // namespace seamhead
