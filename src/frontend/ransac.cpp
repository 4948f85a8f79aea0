#include "mcvio/frontend/ransac.hpp"

#include <Eigen/Eigenvalues>
#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <random>

namespace mcvio {

double epipolarAngle(const Vec3& prev, const Vec3& curr, const Mat3& R_curr_prev, const Vec3& t) {
  const Vec3 r = R_curr_prev * prev;
  const Vec3 normal = t.cross(r);  // normal of the plane through the epipole and the ray
  const double n = normal.norm();
  if (n < 1e-12) return std::acos(std::clamp(r.dot(curr), -1.0, 1.0));  // on the epipole / no translation
  return std::asin(std::min(1.0, std::abs(normal.dot(curr)) / n));
}

namespace {

int iterationsFor(double inlier_ratio, int sample, double confidence, int max_it) {
  const double p = std::pow(inlier_ratio, sample);  // chance that a sample is all inliers
  if (p >= 1.0 - 1e-12) return 1;
  const double denom = std::log1p(-p);  // log(1 - p) without cancellation for tiny p
  if (!(denom < 0.0)) return max_it;
  const double n = std::log(1.0 - confidence) / denom;
  return static_cast<int>(std::clamp(std::ceil(n), 1.0, static_cast<double>(max_it)));
}

// Essential matrix (curr^T E prev = 0) from >= 8 correspondences, rank 2 enforced.
Mat3 essentialFromEight(const std::vector<Vec3>& prev, const std::vector<Vec3>& curr, const int* idx, int n) {
  Eigen::Matrix<double, 9, 9> AtA = Eigen::Matrix<double, 9, 9>::Zero();
  for (int k = 0; k < n; ++k) {
    const Vec3& a = prev[static_cast<std::size_t>(idx[k])];
    const Vec3& b = curr[static_cast<std::size_t>(idx[k])];
    Eigen::Matrix<double, 9, 1> row;
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) row[3 * i + j] = b[i] * a[j];
    AtA += row * row.transpose();
  }
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 9, 9>> es(AtA);
  const Eigen::Matrix<double, 9, 1> e = es.eigenvectors().col(0);
  Mat3 E;
  E << e[0], e[1], e[2], e[3], e[4], e[5], e[6], e[7], e[8];
  Eigen::JacobiSVD<Mat3> svd(E, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Vec3 s = svd.singularValues();
  const double m = 0.5 * (s[0] + s[1]);
  return svd.matrixU() * Vec3(m, m, 0).asDiagonal() * svd.matrixV().transpose();
}

}  // namespace

std::vector<bool> ransacBearings(const std::vector<Vec3>& prev, const std::vector<Vec3>& curr,
                                 const std::optional<Mat3>& R_prev_curr, const RansacOptions& o) {
  const std::size_t n = prev.size();
  std::vector<bool> best(n, true);
  const int sample = R_prev_curr ? 2 : 8;
  if (n < static_cast<std::size_t>(sample) + 2) return best;
  std::mt19937_64 rng(o.seed);
  std::uniform_int_distribution<std::size_t> pick(0, n - 1);
  const double sin_thr = std::sin(o.threshold_rad);
  std::vector<Vec3> rotated;
  if (R_prev_curr) {
    const Mat3 R_cp = R_prev_curr->transpose();
    rotated.resize(n);
    for (std::size_t i = 0; i < n; ++i) rotated[i] = R_cp * prev[i];
  }
  // Inliers of a translation direction t (rotation known) or of an essential matrix E.
  auto scoreT = [&](const Vec3& t_raw, std::vector<bool>& inl) {
    std::size_t count = 0;
    const double tn = t_raw.norm();
    for (std::size_t i = 0; i < n; ++i) {
      bool ok;
      const Vec3 normal = tn < 1e-12 ? Vec3::Zero() : Vec3((t_raw / tn).cross(rotated[i]));
      const double nn = normal.norm();
      // No translation (or a point on the epipole): the rotation alone must explain it.
      ok = nn < 1e-9 ? rotated[i].cross(curr[i]).norm() < sin_thr : std::abs(normal.dot(curr[i])) < sin_thr * nn;
      inl[i] = ok;
      count += ok;
    }
    return count;
  };
  auto scoreE = [&](const Mat3& E, std::vector<bool>& inl) {
    std::size_t count = 0;
    for (std::size_t i = 0; i < n; ++i) {
      const Vec3 plane = E * prev[i];
      const double pn = plane.norm();
      const bool ok = pn > 1e-12 && std::abs(plane.dot(curr[i])) < sin_thr * pn;
      inl[i] = ok;
      count += ok;
    }
    return count;
  };
  std::size_t best_count = 0;
  std::vector<bool> inl(n);
  int iterations = o.max_iterations;
  for (int it = 0; it < iterations; ++it) {
    int idx[8];
    for (int k = 0; k < sample; ++k) {
      bool fresh;
      do {
        idx[k] = static_cast<int>(pick(rng));
        fresh = true;
        for (int j = 0; j < k; ++j) fresh &= idx[j] != idx[k];
      } while (!fresh);
    }
    std::size_t count;
    if (R_prev_curr) {
      // t is orthogonal to (R p_i) x c_i for both samples.
      const Vec3 n1 = rotated[static_cast<std::size_t>(idx[0])].cross(curr[static_cast<std::size_t>(idx[0])]);
      const Vec3 n2 = rotated[static_cast<std::size_t>(idx[1])].cross(curr[static_cast<std::size_t>(idx[1])]);
      count = scoreT(n1.cross(n2), inl);
    } else {
      count = scoreE(essentialFromEight(prev, curr, idx, 8), inl);
    }
    if (count > best_count) {
      best_count = count;
      best = inl;
      iterations = std::min(iterations, iterationsFor(static_cast<double>(count) / static_cast<double>(n), sample,
                                                       o.confidence, o.max_iterations));
    }
  }
  // Refit the model to all inliers of the best sample and take its inliers (once).
  std::vector<int> all;
  for (std::size_t i = 0; i < n; ++i)
    if (best[i]) all.push_back(static_cast<int>(i));
  if (all.size() >= static_cast<std::size_t>(sample) + 2) {
    std::size_t count;
    if (R_prev_curr) {
      Mat3 M = Mat3::Zero();
      for (int i : all) {
        const Vec3 ni = rotated[static_cast<std::size_t>(i)].cross(curr[static_cast<std::size_t>(i)]);
        M += ni * ni.transpose();
      }
      Eigen::SelfAdjointEigenSolver<Mat3> es(M);
      count = scoreT(es.eigenvectors().col(0), inl);
    } else {
      count = scoreE(essentialFromEight(prev, curr, all.data(), static_cast<int>(all.size())), inl);
    }
    if (count >= best_count) best = inl;
  }
  return best;
}

}  // namespace mcvio
