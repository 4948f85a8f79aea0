#include "mcvio/estimator/initialization/ground_scale.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <numeric>

namespace mcvio {

namespace {

constexpr double kDegToRad = M_PI / 180.0;

// The plane n . x = h through `pts` (least squares). Where the points are nearly collinear
// the normal is not determined by them, and `down` is kept.
void fitPlane(const std::vector<Vec3>& pts, const Vec3& down, Vec3& n, double& h) {
  Vec3 mean = Vec3::Zero();
  for (const Vec3& x : pts) mean += x;
  mean /= static_cast<double>(pts.size());
  Mat3 C = Mat3::Zero();
  for (const Vec3& x : pts) C += (x - mean) * (x - mean).transpose();
  const Eigen::SelfAdjointEigenSolver<Mat3> es(C);
  const Vec3 ev = es.eigenvalues();  // ascending
  if (ev[1] > 10 * ev[0]) {
    n = es.eigenvectors().col(0);
    if (n.dot(down) < 0) n = -n;
  } else {
    n = down;
  }
  h = n.dot(mean);
}

}  // namespace

std::optional<GroundScale> groundScale(const std::vector<Vec3>& points, const Vec3& camera, const Vec3& down_in,
                                       const GroundScaleOptions& o) {
  if (!(o.camera_height_m > 0) || !(down_in.norm() > 0)) return std::nullopt;
  const Vec3 down = down_in.normalized();
  const double tan_min = std::tan(o.min_depression_deg * kDegToRad);
  // Candidates: points below the camera by at least the minimum depression, relative to it.
  std::vector<Vec3> cand;
  std::vector<double> log_depth;
  for (const Vec3& X : points) {
    const Vec3 rel = X - camera;
    const double d = rel.dot(down);
    if (!rel.allFinite() || !(d > 0) || d < tan_min * (rel - d * down).norm()) continue;
    cand.push_back(rel);
    log_depth.push_back(std::log(d));
  }
  const std::size_t m = cand.size();
  if (static_cast<int>(m) < o.min_points) return std::nullopt;

  // The first layer: the farthest-below window of log depths (width 2 layer_width) that
  // holds min_points, then the fullest window that starts near it — nothing lies beneath
  // a floor, while box tops and walls lie above it.
  std::vector<std::size_t> order(m);
  std::iota(order.begin(), order.end(), std::size_t{0});
  std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return log_depth[a] < log_depth[b]; });
  const double width = 2 * o.layer_width;
  std::vector<std::size_t> count(m);  // points in the window that starts at sorted index i
  for (std::size_t i = 0, j = 0; i < m; ++i) {
    j = std::max(j, i);
    while (j + 1 < m && log_depth[order[j + 1]] - log_depth[order[i]] <= width) ++j;
    count[i] = j - i + 1;
  }
  std::size_t far = m;
  for (std::size_t i = m; i-- > 0;)
    if (static_cast<int>(count[i]) >= o.min_points) {
      far = i;
      break;
    }
  if (far == m) return std::nullopt;
  std::size_t best = far;
  for (std::size_t i = far; i-- > 0 && log_depth[order[far]] - log_depth[order[i]] <= width;)
    if (count[i] > count[best]) best = i;
  std::vector<Vec3> inliers;
  for (std::size_t k = best; k < best + count[best]; ++k) inliers.push_back(cand[order[k]]);

  // The plane, refitted to the candidates within the tolerance of the last fit.
  Vec3 n = down;
  double h = 0;
  for (int iter = 0; iter < 3; ++iter) {
    if (inliers.size() < 3) return std::nullopt;
    fitPlane(inliers, down, n, h);
    if (!(h > 0)) return std::nullopt;
    inliers.clear();
    for (const Vec3& r : cand)
      if (std::abs(n.dot(r) - h) <= o.plane_tolerance * h) inliers.push_back(r);
  }
  GroundScale out;
  out.points = static_cast<int>(inliers.size());
  out.tilt_deg = std::acos(std::clamp(n.dot(down), -1.0, 1.0)) / kDegToRad;
  double ss = 0;
  for (const Vec3& r : inliers) ss += (n.dot(r) - h) * (n.dot(r) - h);
  const double spread = std::sqrt(ss / std::max(1, out.points - 3));
  // Beneath: farther than the tolerance and three times the floor's own scatter.
  const double beneath = h + std::max(o.plane_tolerance * h, 3 * spread);
  for (const Vec3& r : cand)
    if (n.dot(r) > beneath) ++out.below;
  if (out.points < o.min_points || out.tilt_deg > o.max_tilt_deg ||
      out.below > o.max_below_fraction * static_cast<double>(m))
    return std::nullopt;
  const double rel = std::hypot(spread / std::sqrt(static_cast<double>(out.points)) / h, o.model_rel_sigma);
  out.scale = o.camera_height_m / h;
  out.sigma = rel * out.scale;
  return out;
}

}  // namespace mcvio
