#pragma once
// 6x6 symmetric positive definite systems by Cholesky, for the affine warps (private to the
// front-end core; double precision, the matrices are sums over a whole window).
#include <cmath>

namespace mcvio::fe::detail {

/// Lower factor L with H = L L^T; false if H is not positive definite.
inline bool cholesky6(const double H[6][6], double L[6][6]) {
  for (int i = 0; i < 6; ++i)
    for (int j = 0; j <= i; ++j) {
      double s = H[i][j];
      for (int k = 0; k < j; ++k) s -= L[i][k] * L[j][k];
      if (i == j) {
        if (!(s > 1e-9)) return false;
        L[i][i] = std::sqrt(s);
      } else {
        L[i][j] = s / L[j][j];
      }
    }
  return true;
}

/// Solves L L^T x = b.
inline void solveCholesky6(const double L[6][6], const double b[6], double x[6]) {
  double y[6];
  for (int i = 0; i < 6; ++i) {
    double s = b[i];
    for (int k = 0; k < i; ++k) s -= L[i][k] * y[k];
    y[i] = s / L[i][i];
  }
  for (int i = 5; i >= 0; --i) {
    double s = y[i];
    for (int k = i + 1; k < 6; ++k) s -= L[k][i] * x[k];
    x[i] = s / L[i][i];
  }
}

}  // namespace mcvio::fe::detail
