#include "mcvio/estimator/initialization/five_point.hpp"

#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <Eigen/SVD>
#include <array>
#include <cmath>
#include <random>

#include "mcvio/estimator/feature_manager.hpp"

namespace mcvio {

namespace {

// A polynomial of degree <= 3 in x, y, z: dense coefficients indexed by exponents.
struct Poly {
  std::array<double, 64> c{};  // c[a*16 + b*4 + d] for x^a y^b z^d
  static Poly linear(double x, double y, double z, double w) {
    Poly p;
    p.c[16] = x;
    p.c[4] = y;
    p.c[1] = z;
    p.c[0] = w;
    return p;
  }
  Poly operator+(const Poly& o) const {
    Poly r;
    for (int i = 0; i < 64; ++i) r.c[i] = c[i] + o.c[i];
    return r;
  }
  Poly operator-(const Poly& o) const {
    Poly r;
    for (int i = 0; i < 64; ++i) r.c[i] = c[i] - o.c[i];
    return r;
  }
  Poly operator*(double s) const {
    Poly r;
    for (int i = 0; i < 64; ++i) r.c[i] = c[i] * s;
    return r;
  }
  Poly operator*(const Poly& o) const {  // products stay within degree 3 here
    Poly r;
    for (int a = 0; a < 4; ++a)
      for (int b = 0; b < 4 - a; ++b)
        for (int d = 0; d < 4 - a - b; ++d) {
          const double v = c[a * 16 + b * 4 + d];
          if (v == 0) continue;
          for (int e = 0; e + a < 4; ++e)
            for (int f = 0; f + b + e + a < 4; ++f)
              for (int g = 0; g + d + a + b + e + f < 4; ++g) {
                const double w = o.c[e * 16 + f * 4 + g];
                if (w != 0) r.c[(a + e) * 16 + (b + f) * 4 + (d + g)] += v * w;
              }
        }
    return r;
  }
};

// The 20 monomials in graded reverse-lexicographic order: the ten cubics, then the
// action-matrix basis x^2 xy xz y^2 yz z^2 x y z 1.
constexpr int kMonomials[20][3] = {{3, 0, 0}, {2, 1, 0}, {2, 0, 1}, {1, 2, 0}, {1, 1, 1}, {1, 0, 2}, {0, 3, 0},
                                   {0, 2, 1}, {0, 1, 2}, {0, 0, 3}, {2, 0, 0}, {1, 1, 0}, {1, 0, 1}, {0, 2, 0},
                                   {0, 1, 1}, {0, 0, 2}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}, {0, 0, 0}};

}  // namespace

std::vector<Mat3> fivePointEssential(const Vec3* b1, const Vec3* b2) {
  // Epipolar constraints b2^T E b1 = 0 on the row-major entries of E.
  Eigen::Matrix<double, 5, 9> Q;
  for (int i = 0; i < 5; ++i)
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) Q(i, r * 3 + c) = b2[i][r] * b1[i][c];
  Eigen::JacobiSVD<Eigen::Matrix<double, 5, 9>> svd(Q, Eigen::ComputeFullV);
  const Eigen::Matrix<double, 9, 9> V = svd.matrixV();
  // E = x X + y Y + z Z + W over the four null-space vectors.
  std::array<std::array<Poly, 3>, 3> E;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) {
      const int k = r * 3 + c;
      E[r][c] = Poly::linear(V(k, 5), V(k, 6), V(k, 7), V(k, 8));
    }
  std::vector<Poly> eqs;
  // det(E) = 0.
  eqs.push_back(E[0][0] * (E[1][1] * E[2][2] - E[1][2] * E[2][1]) - E[0][1] * (E[1][0] * E[2][2] - E[1][2] * E[2][0]) +
                E[0][2] * (E[1][0] * E[2][1] - E[1][1] * E[2][0]));
  // 2 E E^T E - tr(E E^T) E = 0 (nine equations).
  std::array<std::array<Poly, 3>, 3> EEt;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) EEt[r][c] = E[r][0] * E[c][0] + E[r][1] * E[c][1] + E[r][2] * E[c][2];
  const Poly tr = EEt[0][0] + EEt[1][1] + EEt[2][2];
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c)
      eqs.push_back((EEt[r][0] * E[0][c] + EEt[r][1] * E[1][c] + EEt[r][2] * E[2][c]) * 2.0 - tr * E[r][c]);
  Eigen::Matrix<double, 10, 20> M;
  for (int i = 0; i < 10; ++i)
    for (int m = 0; m < 20; ++m) {
      const auto& e = kMonomials[m];
      M(i, m) = eqs[static_cast<std::size_t>(i)].c[e[0] * 16 + e[1] * 4 + e[2]];
    }
  // Gauss-Jordan: cubics = -B * basis.
  Eigen::FullPivLU<Eigen::Matrix<double, 10, 10>> lu(M.leftCols<10>());
  if (!lu.isInvertible()) return {};
  const Eigen::Matrix<double, 10, 10> B = lu.solve(M.rightCols<10>());
  // Action matrix of multiplication by x on the basis: x * basis_i in the basis.
  Eigen::Matrix<double, 10, 10> A = Eigen::Matrix<double, 10, 10>::Zero();
  for (int i = 0; i < 6; ++i) A.row(i) = -B.row(i);  // x*x^2 = x^3, x*xy = x^2 y, ... x*z^2 = x z^2
  A(6, 0) = 1;  // x * x = x^2
  A(7, 1) = 1;  // x * y = xy
  A(8, 2) = 1;  // x * z = xz
  A(9, 6) = 1;  // x * 1 = x
  Eigen::EigenSolver<Eigen::Matrix<double, 10, 10>> es(A);
  std::vector<Mat3> out;
  for (int k = 0; k < 10; ++k) {
    if (std::abs(es.eigenvalues()[k].imag()) > 1e-8 * std::max(1.0, std::abs(es.eigenvalues()[k].real()))) continue;
    const Eigen::Matrix<double, 10, 1> v = es.eigenvectors().col(k).real();
    if (std::abs(v[9]) < 1e-12) continue;
    const double x = v[6] / v[9], y = v[7] / v[9], z = v[8] / v[9];
    Mat3 Em;
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) {
        const int i = r * 3 + c;
        Em(r, c) = x * V(i, 5) + y * V(i, 6) + z * V(i, 7) + V(i, 8);
      }
    const double n = Em.norm();
    if (n > 0 && Em.allFinite()) out.push_back(Em / n);
  }
  return out;
}

double sampsonError(const Mat3& E, const Vec3& b1, const Vec3& b2) {
  const double e = b2.dot(E * b1);
  // Gradients of the constraint, projected on each bearing's tangent plane.
  const Vec3 g1 = E.transpose() * b2, g2 = E * b1;
  const Vec3 p1 = g1 - g1.dot(b1) * b1, p2 = g2 - g2.dot(b2) * b2;
  const double d = p1.squaredNorm() + p2.squaredNorm();
  return d > 1e-30 ? e * e / d : 1e30;
}

std::optional<RelativePose> decomposeEssential(const Mat3& E, const std::vector<Vec3>& b1, const std::vector<Vec3>& b2,
                                               const std::vector<char>& use) {
  Eigen::JacobiSVD<Mat3> svd(E, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Mat3 U = svd.matrixU(), V = svd.matrixV();
  if (U.determinant() < 0) U = -U;
  if (V.determinant() < 0) V = -V;
  Mat3 W;
  W << 0, -1, 0, 1, 0, 0, 0, 0, 1;
  const Mat3 Ra = U * W * V.transpose(), Rb = U * W.transpose() * V.transpose();
  const Vec3 t = U.col(2);
  std::optional<RelativePose> best;
  for (const Mat3& R : {Ra, Rb})
    for (double sign : {1.0, -1.0}) {
      RelativePose p{R, sign * t, 0};
      // Depths along both rays: lambda2 b2 = lambda1 R b1 + t.
      for (std::size_t i = 0; i < b1.size(); ++i) {
        if (!use.empty() && !use[i]) continue;
        const Vec3 a = R * b1[i];
        Eigen::Matrix<double, 3, 2> A;
        A.col(0) = a;
        A.col(1) = -b2[i];
        const Eigen::Vector2d l = (A.transpose() * A).ldlt().solve(-A.transpose() * p.t);
        if (l[0] > 0 && l[1] > 0) ++p.in_front;
      }
      if (!best || p.in_front > best->in_front) best = p;
    }
  int total = 0;
  for (std::size_t i = 0; i < b1.size(); ++i) total += use.empty() || use[i];
  if (!best || best->in_front * 2 <= total) return std::nullopt;
  return best;
}

std::optional<FivePointResult> fivePointRansac(const std::vector<Vec3>& b1, const std::vector<Vec3>& b2,
                                               const FivePointRansacOptions& o) {
  const std::size_t n = b1.size();
  if (n < 8 || b2.size() != n) return std::nullopt;
  std::mt19937_64 rng(o.seed);
  std::uniform_int_distribution<std::size_t> pick(0, n - 1);
  const double th2 = o.threshold_rad * o.threshold_rad;
  FivePointResult best;
  int iterations = o.max_iterations;
  for (int it = 0; it < iterations; ++it) {
    std::array<std::size_t, 5> idx;
    for (int k = 0; k < 5; ++k) {
      bool again = true;
      while (again) {
        idx[static_cast<std::size_t>(k)] = pick(rng);
        again = false;
        for (int j = 0; j < k; ++j) again |= idx[static_cast<std::size_t>(j)] == idx[static_cast<std::size_t>(k)];
      }
    }
    Vec3 s1[5], s2[5];
    for (int k = 0; k < 5; ++k) s1[k] = b1[idx[static_cast<std::size_t>(k)]], s2[k] = b2[idx[static_cast<std::size_t>(k)]];
    for (const Mat3& E : fivePointEssential(s1, s2)) {
      int count = 0;
      for (std::size_t i = 0; i < n; ++i) count += sampsonError(E, b1[i], b2[i]) < th2;
      if (count > best.inlier_count) {
        best.inlier_count = count;
        best.E = E;
        // Adaptive stopping: enough iterations for the inlier ratio seen so far.
        const double w = static_cast<double>(count) / static_cast<double>(n);
        const double denom = std::log(std::max(1e-12, 1 - std::pow(w, 5)));
        if (denom < 0) iterations = std::min(o.max_iterations, static_cast<int>(std::ceil(std::log(1 - o.confidence) / denom)) + 1);
      }
    }
  }
  if (best.inlier_count < 8) return std::nullopt;
  best.inliers.assign(n, 0);
  for (std::size_t i = 0; i < n; ++i) best.inliers[i] = sampsonError(best.E, b1[i], b2[i]) < th2;
  const auto pose = decomposeEssential(best.E, b1, b2, best.inliers);
  if (!pose) return std::nullopt;
  best.pose = *pose;
  return best;
}

}  // namespace mcvio
