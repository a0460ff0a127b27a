// Seams without a visible gap, from the workpiece model (algo/primitives.h): the intersection of two
// fitted surfaces, sampled at a fixed spacing and limited to a region of interest and to where both
// surfaces are seen.
// * plane ∩ plane (fillet, T-joint): direction n1 x n2, the point of the line nearest to the planes'
//   centroids (x0 = (d1 (n2 x u) + d2 (u x n1)) / |u|^2, u = n1 x n2, then projected), clipped to the box
//   (slab method), sampled at `spacing_mm` along the line;
// * cylinder ∩ cylinder (saddle, branch on header): each generator line of the smaller ("branch")
//   cylinder, p(s) = a + s d + r (cos phi e1 + sin phi e2), meets the larger one where
//   |(p(s) - a') x d'|^2 = r'^2, a quadratic in s; of its real roots the one inside the box and nearest
//   to the branch's visible middle (axis_point_mm) is taken, so every curve point lies on both surfaces
//   exactly. phi is sampled densely (dense_steps), the runs of phi with a root become pieces, and each
//   piece is resampled at `spacing_mm` of its arc length (phi interpolated on the dense polyline, the
//   point recomputed exactly); a closed ring (roots for every phi) is one piece with closed = true.
// Both then keep only samples the caller's predicate accepts (SeenBy), splitting pieces where it
// refuses. Robot frame, mm. No allocation: the output's capacity is fixed when it is configured.
#pragma once

#include <Eigen/Core>
#include <span>

#include "algo/core/status.h"
#include "algo/primitives.h"
#include "algo/seam_types.h"
#include "config/limits.h"

namespace seamhead {

struct Box3 {
  Eigen::Vector3d min_mm = Eigen::Vector3d::Zero(), max_mm = Eigen::Vector3d::Zero();
  bool Contains(const Eigen::Vector3d& p) const {
    return (p.array() >= min_mm.array()).all() && (p.array() <= max_mm.array()).all();
  }
};

// "Is this curve point seen on both surfaces?" — a function pointer and its context (no allocation, no
// std::function). An empty predicate accepts every point.
struct SeenBy {
  bool (*fn)(const void* context, const Eigen::Vector3d& p_mm) = nullptr;
  const void* context = nullptr;
  bool operator()(const Eigen::Vector3d& p) const { return fn == nullptr || fn(context, p); }
};

// A predicate from two point sets (e.g. the inliers of the two surfaces): a point is seen when both sets
// have a point within radius_mm of it. Brute force: O(|a| + |b|) per query; keep the sets small (a
// strided sample).
struct NearBothPointSets {
  std::span<const Eigen::Vector3d> a, b;
  double radius_mm = 2;
  static bool Test(const void* self, const Eigen::Vector3d& p);
  SeenBy predicate() const { return {&NearBothPointSets::Test, this}; }
};

// Ordered curve samples in pieces (SeamRange::closed for a ring); configure its capacity first, e.g.
// limits::kMaxSeamPathPoints.
using IntersectionCurve = SeamPieceList<CurveSample>;

struct Line3 {
  Eigen::Vector3d point_mm = Eigen::Vector3d::Zero();
  Eigen::Vector3d direction = Eigen::Vector3d::UnitX();  // unit
};

// The intersection line of two planes (Primitive::Type::kPlane). kInvalidArgument when either is not a
// plane or they are within min_angle_deg of parallel.
Result<Line3> IntersectPlanes(const Primitive& a, const Primitive& b, double min_angle_deg = 5);

struct IntersectionConfig {
  double spacing_mm = 1;      // [0.01, 100]
  double min_angle_deg = 5;   // planes: refuse nearer to parallel; cylinders: axes nearer to parallel
  int dense_steps = 2048;     // cylinders: phi samples around the branch, [64, 65536]
  int min_piece_samples = 3;  // shorter pieces (after the predicate) are dropped
};

// Plane ∩ plane inside `roi`, kept where `seen` holds. An empty result (the line misses the box or
// nothing is seen) is not an error: curve->pieces is empty.
Status IntersectPlanesInBox(const Primitive& a, const Primitive& b, const Box3& roi, const SeenBy& seen,
                            const IntersectionConfig& config, IntersectionCurve* curve);

// Cylinder ∩ cylinder inside `roi`, kept where `seen` holds. kInvalidArgument when either is not a
// cylinder, a radius is not positive, or the axes are within min_angle_deg of parallel.
Status IntersectCylindersInBox(const Primitive& a, const Primitive& b, const Box3& roi, const SeenBy& seen,
                               const IntersectionConfig& config, IntersectionCurve* curve);

}  // namespace seamhead
