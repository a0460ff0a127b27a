// Edge-preserving smoothing of a disparity map by Perona–Malik anisotropic diffusion (Perona & Malik
// 1990, PAMI 12(7)), explicit 4-neighbour scheme, a fixed number of iterations:
//   d(p) <- d(p) + lambda * sum_{q in N4(p)} g(d(q) - d(p)) * (d(q) - d(p)),   g(s) = 1 / (1 + (s/K)^2)
// Stable for lambda <= 0.25. An edge carries no flux when either end is invalid (kInvalidDisparity)
// or its difference exceeds max_step_px, so invalid pixels stay invalid (and do not pull their
// neighbours) and depth jumps stay sharp. All quantities in disparity px. In place; no allocation
// after Configure().
#pragma once

#include <memory>

#include "algo/core/image.h"
#include "algo/core/status.h"

namespace seamhead {

struct DiffusionConfig {
  bool enabled = false;
  int iterations = 10;       // [1, 200]
  float k_px = 0.5f;         // edge-stopping strength K: differences well above K hardly diffuse
  float lambda = 0.2f;       // step, (0, 0.25]
  float max_step_px = 1.0f;  // an edge with a larger difference carries no flux at all
};

// kOutOfRange with the offending key when a value is outside its range.
Status ValidateDiffusionConfig(const DiffusionConfig& config);

class DisparityDiffusion {
 public:
  Status Configure(int width, int height);  // allocates three row buffers
  // Does nothing when !config.enabled. kInvalidArgument on a size other than configured.
  Status Apply(ImageView<float> disparity, const DiffusionConfig& config);

 private:
  int width_ = 0, height_ = 0;
  std::unique_ptr<float[]> row_, flux_h_, flux_v_;  // flux_v_ holds two rows: up and down
};

}  // namespace seamhead
