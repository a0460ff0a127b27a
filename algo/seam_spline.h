// Cubic smoothing spline y = f(t) (Reinsch 1967; Green & Silverman 1994 §2.3): minimises
// sum w_i (y_i - f(t_i))^2 + lambda * integral f''(t)^2 dt over natural cubic splines with knots at the
// data, solved as (R + lambda Q^T W^-1 Q) gamma = Q^T y, a pentadiagonal system, O(n). lambda = s^4 where
// s is the smoothing scale in units of t (the equivalent kernel's width, Silverman 1984); s = 0
// interpolates, a large s tends to the weighted regression line. Configure() allocates for n points;
// Fit() and Eval() do not.
#pragma once

#include <memory>

#include "algo/core/status.h"

namespace seamhead {

class SmoothingSpline {
 public:
  Status Configure(int max_points);
  // t strictly increasing, w > 0 (null = all 1), n >= 2; all finite. s >= 0.
  Status Fit(const double* t, const double* y, const double* w, int n, double s);
  // Value and (if `slope`) first derivative at t; linear beyond the ends (natural spline).
  double Eval(double t, double* slope = nullptr) const;
  // Fitted value at data point i.
  double fitted(int i) const { return g_[i]; }
  int size() const { return n_; }

 private:
  int capacity_ = 0, n_ = 0;
  std::unique_ptr<double[]> t_, g_, gamma_, band_;
};

}  // namespace seamhead
