// Symmetric positive definite band matrices for the seam splines (algo/seam_spline.h, algo/bspline.h):
// in-place Cholesky factorisation A = L L^T and solves, O(n b^2), no allocation (Golub & Van Loan 4.3).
// Storage: lower band, band[i * (b + 1) + k] = A(i, i - k) for k in [0, b].
#pragma once

#include <algorithm>
#include <cmath>

namespace seamhead::band {

// False if A is not (numerically) positive definite; band then holds garbage.
inline bool Factor(double* band, int n, int b) {
  const int s = b + 1;
  for (int i = 0; i < n; ++i) {
    for (int j = std::max(0, i - b); j <= i; ++j) {
      double v = band[i * s + (i - j)];
      for (int k = std::max(0, i - b); k < j; ++k) v -= band[i * s + (i - k)] * band[j * s + (j - k)];
      if (i == j) {
        if (!(v > 1e-300) || !std::isfinite(v)) return false;
        band[i * s] = std::sqrt(v);
      } else {
        band[i * s + (i - j)] = v / band[j * s];
      }
    }
  }
  return true;
}

// Solves L L^T x = rhs in place; rhs has `stride` doubles per row, column `col` is used.
inline void Solve(const double* band, int n, int b, double* rhs, int stride, int col) {
  const int s = b + 1;
  for (int i = 0; i < n; ++i) {
    double v = rhs[i * stride + col];
    for (int k = std::max(0, i - b); k < i; ++k) v -= band[i * s + (i - k)] * rhs[k * stride + col];
    rhs[i * stride + col] = v / band[i * s];
  }
  for (int i = n - 1; i >= 0; --i) {
    double v = rhs[i * stride + col];
    for (int k = i + 1; k <= std::min(n - 1, i + b); ++k) v -= band[k * s + (k - i)] * rhs[k * stride + col];
    rhs[i * stride + col] = v / band[i * s];
  }
}

}  // namespace seamhead::band
