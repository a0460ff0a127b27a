// One fitted surface per segmented region, fixed size (robot frame, mm): what the workpiece model
// reports and the controller link will send. Fields of the other types keep their defaults.
#pragma once

#include <Eigen/Core>

namespace seamhead {

struct Primitive {
  enum class Type { kPlane, kCylinder, kQuadric };
  Type type = Type::kPlane;
  int region = 0;           // label in the segmentation's label image
  int points = 0;           // pixels of the region
  int inliers = 0;          // of them within the fit's inlier threshold
  double rms_mm = 0;        // inliers' distance rms (orthogonal, geometric, Sampson for a quadric)
  double plane_rms_mm = 0;  // rms of the region's plane fit, for comparison
  // Plane: unit normal (toward the viewpoint when one is configured, else its largest component > 0),
  // centroid of the inliers, and the inliers' minimum-area rectangle in the plane: [length, width],
  // corners in order around it.
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ(), point_mm = Eigen::Vector3d::Zero();
  bool has_extent = false;
  double extent_mm[2] = {0, 0};
  Eigen::Vector3d corners_mm[4] = {Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(),
                                   Eigen::Vector3d::Zero()};
  // Cylinder: unit axis, the axis point at the middle of the inliers' extent along it, radius, extent.
  Eigen::Vector3d axis_dir = Eigen::Vector3d::UnitZ(), axis_point_mm = Eigen::Vector3d::Zero();
  double radius_mm = 0, length_mm = 0;
  // Quadric: unit coefficients of q0 x^2 + q1 y^2 + q2 z^2 + q3 xy + q4 xz + q5 yz + q6 x + q7 y + q8 z + q9.
  double quadric[10] = {};
};

inline const char* TypeName(Primitive::Type type) {
  switch (type) {
    case Primitive::Type::kPlane:
      return "plane";
    case Primitive::Type::kCylinder:
      return "cylinder";
    case Primitive::Type::kQuadric:
      return "quadric";
  }
  return "unknown";
}

}  // namespace seamhead
