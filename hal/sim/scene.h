// Scene geometry for the simulated sensor head: planes (finite rectangles or
// infinite), boxes and cylinders in the robot base frame, mm.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <string>

#include "algo/core/status.h"
#include "config/limits.h"

namespace seamhead::sim {

struct Material {
  double albedo = 0.45;    // diffuse reflectance 0..1
  double specular = 0.2;   // Blinn–Phong specular weight
  double shininess = 200;  // Blinn–Phong exponent (steel: 100–1000)
  // Optional printed chessboard on a plane: checker_cols x checker_rows
  // squares of checker_mm, centred on the plane's origin, the square at the
  // local (-x, -y) corner dark; outside the board the albedo above holds.
  double checker_mm = 0;
  int checker_cols = 0, checker_rows = 0;
  double dark_albedo = 0.04;

  // Diffuse albedo at a point of the primitive's local frame.
  double AlbedoAt(const Eigen::Vector3d& local) const;
};

struct Primitive {
  enum class Type { kPlane, kBox, kCylinder };
  Type type = Type::kPlane;
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();  // local -> robot frame
  // plane: size x,y (0 = unbounded), normal = local +z.
  // box: full edge lengths x,y,z centred on the origin.
  // cylinder: radius = size.x, length = size.z along local z, centred.
  Eigen::Vector3d size = Eigen::Vector3d::Zero();
  Material material;
};

struct Hit {
  double t = 0;            // ray parameter (ray direction is unit: mm)
  Eigen::Vector3d normal;  // unit, robot frame, facing the ray origin
  int object = -1;
  Eigen::Vector3d local = Eigen::Vector3d::Zero();  // hit point in the primitive's frame
};

class Scene {
 public:
  Status Add(const Primitive& p);
  int size() const { return count_; }
  const Primitive& object(int i) const { return objects_[i]; }
  // Nearest hit with t in (t_min, t_max); dir must be unit length.
  bool Intersect(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir, double t_min, double t_max,
                 Hit* hit) const;

 private:
  std::array<Primitive, limits::kMaxSceneObjects> objects_;
  std::array<Eigen::Isometry3d, limits::kMaxSceneObjects> inverse_;
  int count_ = 0;
};

}  // namespace seamhead::sim
