// Cubic B-spline space curves for the 3-D seam: least-squares fit (Piegl & Tiller, The NURBS Book, 2nd ed.,
// §9.4.1) with chord-length parameters, clamped knots placed uniformly or by averaging the parameters
// (eq. 9.68-9.69), a smoothing penalty on the second divided differences of the control points (the
// control points R_j of C'', so a straight, uniformly parametrised line costs nothing and the ends are not
// stretched), weighted as s^4 * integral |d2C/ds2|^2 ds against the squared residuals per unit length
// (P-splines, Eilers & Marx 1996, on a clamped basis; s = smoothing_mm), and parameter correction (each
// interior point's parameter moved to its foot point by Newton's method, then a refit; Hoschek 1988).
// Evaluation by de Boor's basis functions with derivatives (Piegl & Tiller A2.3); arc length by 5-point
// Gauss-Legendre quadrature; resampling at a fixed spacing along arc length. Units: mm.
// BSplineCurve has a fixed capacity (limits::kMaxSeamControlPoints); BSplineFitter::Configure()
// allocates its buffers, Fit() and the other calls allocate nothing.
#pragma once

#include <Eigen/Core>
#include <memory>
#include <span>

#include "algo/core/status.h"
#include "config/limits.h"

namespace seamhead {

struct BSplineCurve {
  static constexpr int kDegree = 3;
  static constexpr int kMaxControl = limits::kMaxSeamControlPoints;
  int count = 0;                                 // control points, [4, kMaxControl]
  Eigen::Vector3d control[kMaxControl];          // mm
  double knots[kMaxControl + kDegree + 1] = {};  // count + 4, clamped to [0, 1]
  double length_mm = 0;                          // arc length over [0, 1]
  int knot_count() const { return count + kDegree + 1; }
};

// Position at parameter u in [0, 1] (clamped); optional first and second derivatives d/du.
Eigen::Vector3d EvaluateBSpline(const BSplineCurve& curve, double u, Eigen::Vector3d* d1 = nullptr,
                                Eigen::Vector3d* d2 = nullptr);
// Unit tangent at u (along increasing u); UnitX if the derivative vanishes.
Eigen::Vector3d BSplineTangent(const BSplineCurve& curve, double u);
// Arc length between parameters u0 <= u1.
double BSplineArcLength(const BSplineCurve& curve, double u0, double u1);

struct PathSample {
  Eigen::Vector3d position_mm = Eigen::Vector3d::Zero();
  Eigen::Vector3d tangent = Eigen::Vector3d::UnitX();  // unit
  double s_mm = 0;                                     // arc length from the start
  double u = 0;                                        // curve parameter
};

// Samples at s = 0, spacing, 2 spacing, ... <= length_mm (the last sample is within one spacing of the
// end). *count samples written; kResourceExhausted if `out` is too short, kInvalidArgument for a
// spacing outside [0.01, 1000] mm or an empty curve.
Status ResampleByArcLength(const BSplineCurve& curve, double spacing_mm, std::span<PathSample> out,
                           int* count);

struct BSplineFitConfig {
  enum class Knots { kUniform, kAveraged };
  Knots knots = Knots::kAveraged;
  double control_spacing_mm = 5;  // about one control point per this much chord length, (0, 1000]
  int max_control_points = limits::kMaxSeamControlPoints;  // [4, kMaxSeamControlPoints]
  double smoothing_mm = 4;        // smoothing scale s (see above), [0, 1000]; 0 = plain least squares
  int parameter_corrections = 2;  // [0, 10]
};

Status ValidateBSplineFitConfig(const BSplineFitConfig& config);

struct BSplineFitStats {
  int points = 0;
  int control_points = 0;
  double rms_mm = 0;  // point to curve (at the final parameters)
  double max_mm = 0;
};

class BSplineFitter {
 public:
  // Buffers for fits of up to max_points points.
  Status Configure(int max_points);
  // Points ordered along the curve. kInvalidArgument for fewer than 4 points, non-finite points or points
  // spanning less than 1e-6 mm; kResourceExhausted beyond the configured capacity.
  Status Fit(std::span<const Eigen::Vector3d> points, const BSplineFitConfig& config, BSplineCurve* curve,
             BSplineFitStats* stats = nullptr);

 private:
  Status Solve(std::span<const Eigen::Vector3d> points, double lambda, BSplineCurve* curve);

  int capacity_ = 0;
  std::unique_ptr<double[]> u_, chord_, band_, rhs_;
};

}  // namespace seamhead
