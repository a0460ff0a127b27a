// Fitted-surface records as tests build them by hand (algo/primitives.h).
#pragma once

#include <Eigen/Core>

#include "algo/primitives.h"

namespace seamhead::test {

// A plane primitive: unit normal n, a point p on it, its region label.
inline Primitive PlanePrimitive(const Eigen::Vector3d& n, const Eigen::Vector3d& p, int region) {
  Primitive s;
  s.type = Primitive::Type::kPlane;
  s.normal = n.normalized();
  s.point_mm = p;
  s.region = region;
  return s;
}

}  // namespace seamhead::test
