// Minimum-area rectangle of points in a plane (robot frame, mm): the points within max_distance_mm of
// the plane are projected into it; points inside the octagon of the 8 extreme points are discarded
// (Akl & Toussaint 1978), the convex hull of the rest is Andrew's monotone chain (1979), and rotating
// calipers (Toussaint 1983) try every hull edge as a side (Freeman & Shapira 1975: the optimum has one).
// Buffers are sized at Configure(); Fit() allocates nothing.
#pragma once

#include <Eigen/Core>
#include <memory>
#include <span>

#include "algo/core/status.h"

namespace seamhead {

struct PlaneRectangle {
  double extent_mm[2] = {0, 0};   // [length, width], length >= width
  Eigen::Vector3d corners_mm[4];  // in the plane, in order around the rectangle
  Eigen::Vector3d center_mm = Eigen::Vector3d::Zero();
  Eigen::Vector3d length_dir = Eigen::Vector3d::UnitX(), width_dir = Eigen::Vector3d::UnitY();  // unit
  int points = 0;  // points used (within max_distance_mm)
  int hull_vertices = 0;
};

class MinAreaRectangle {
 public:
  Status Configure(int max_points);
  // kResourceExhausted above the configured point count; kInvalidArgument for fewer than 3 usable
  // points, collinear points, a normal that is not a unit vector, non-finite input.
  Result<PlaneRectangle> Fit(std::span<const Eigen::Vector3d> points, const Eigen::Vector3d& normal,
                             const Eigen::Vector3d& point_mm, double max_distance_mm);

  struct Point2 {
    double x, y;
  };

 private:
  int capacity_ = 0;
  std::unique_ptr<Point2[]> pts_, hull_;
};

}  // namespace seamhead
