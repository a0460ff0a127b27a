// Per-surface accuracy of a disparity image against the simulator's exact
// geometry (host): the figures of docs/accuracy.md.
//
// The truth of every rectified left pixel is traced once (SurfaceTruth); any
// disparity image in that rectified geometry (seamhead's, the test oracle's)
// is then evaluated per true surface (a plane, a box face, a cylinder side or
// cap). The error of a pixel is the signed distance of its cloud point from the
// true surface, along the true normal at the point the pixel sees (positive:
// toward the camera): for planes that is the point-to-plane distance exactly,
// for the cylinders of the scenes (radius >= 30 mm) within 0.1 % for errors
// below 1 mm.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "algo/calibration.h"
#include "algo/core/image.h"
#include "firmware/targets/sim/sim_target.h"

namespace seamhead::tools {

class SurfaceTruth {
 public:
  // A true surface: scene object and face (sim::SimHead::Truth::face).
  struct Surface {
    int object = -1, face = 0;
    std::string name;  // "plane 0", "box 1 +z", "cylinder 2 side", ...
    int lit_pixels = 0;  // truth pixels: lit, seen by both cameras, inside both rectified images
  };

  // Traces every rectified left pixel the remap table covers (stride 1).
  static SurfaceTruth Trace(const fw::SimTarget& target);

  int width() const { return width_; }
  int height() const { return height_; }
  const std::vector<Surface>& surfaces() const { return surfaces_; }
  // Index into surfaces() of pixel (x, y), or -1 when it is not a truth pixel.
  int SurfaceAt(int x, int y) const { return label_[static_cast<std::size_t>(y) * width_ + x]; }
  const Rectification& rectification() const { return rect_; }

 // True point and unit normal (toward the camera) of a truth pixel, rectified left frame, mm.
  const Eigen::Vector3f& point(int x, int y) const { return point_[static_cast<std::size_t>(y) * width_ + x]; }
  const Eigen::Vector3f& normal(int x, int y) const { return normal_[static_cast<std::size_t>(y) * width_ + x]; }
  // The true disparity of a truth pixel (x_left - x_right, rectified px).
  float disparity(int x, int y) const { return disparity_[static_cast<std::size_t>(y) * width_ + x]; }

 private:
  int width_ = 0, height_ = 0;
  Rectification rect_;
  std::vector<Surface> surfaces_;
  std::vector<int> label_;                 // surface index per pixel, -1: none
  std::vector<Eigen::Vector3f> point_;     // true point, rectified left frame, mm
  std::vector<Eigen::Vector3f> normal_;    // unit true normal, rectified left frame, toward the camera
  std::vector<float> disparity_;           // true disparity, px
};

struct SurfaceAccuracy {
  int surface = -1;      // index into SurfaceTruth::surfaces()
  int lit_pixels = 0;    // truth pixels of the surface
  int points = 0;        // of those, pixels with a disparity (and in the mask, when one is given)
  int valid = 0;         // of those, pixels with a disparity, mask or not
  double rms_mm = 0, mean_signed_mm = 0, mean_abs_mm = 0, p95_mm = 0, max_abs_mm = 0;
  double bad_1mm_fraction = 0;  // points more than 1 mm from the surface
  double valid_fraction = 0;    // valid / lit_pixels
};

struct SurfaceReport {
  std::vector<SurfaceAccuracy> surfaces;  // one per SurfaceTruth surface, same order
  SurfaceAccuracy all;                    // every truth pixel together (surface = -1)
  int outside_truth = 0;  // disparities where the truth says nothing is seen by both cameras
};

// Per-surface figures of `disparity` (rectified left, px; invalid entries fail
// IsValidDisparity). With `mask` (same size, nonzero = counted), only the
// masked pixels count as points: the figures on the pixels two matchers both
// keep. Valid fractions always count every valid pixel of `disparity`.
SurfaceReport EvaluateSurfaces(const SurfaceTruth& truth, ImageView<const float> disparity,
                               ImageView<const std::uint8_t> mask = {});

// The mask of pixels valid in both disparity images.
Image<std::uint8_t> BothValid(ImageView<const float> a, ImageView<const float> b);

// Signed error (mm) per pixel of `disparity` against the truth, NaN where none.
Image<float> SurfaceErrorMap(const SurfaceTruth& truth, ImageView<const float> disparity);
// The true disparity of every truth pixel, NaN elsewhere.
Image<float> TrueDisparityMap(const SurfaceTruth& truth);

}  // namespace seamhead::tools
