#include "mcvio/loop/absolute_pose.hpp"

#include "mcvio/loop/heading.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <array>
#include <cmath>

namespace mcvio {
namespace {

// The body pose as 4 parameters [psi, t] about the attitude.
Pose poseOf(const Eigen::Vector4d& x, const Mat3& R_att) {
  return Pose(rotationAboutZ(x[0]) * R_att, x.tail<3>());
}

// Rays in the frame turned back by the unknown yaw: the camera's origin o and direction d as
// the attitude puts them. The condition d x (Rz^T X - Rz^T t - o) = 0 is linear in
// (cos psi, sin psi, u = Rz^T t): three rows per point, of rank two.
std::optional<Eigen::Vector4d> linearHypothesis(const std::vector<PointBearing>& cs, const std::array<int, 3>& idx,
                                                const std::vector<Pose>& T_body_cam, const Mat3& R_att) {
  Eigen::Matrix<double, 9, 5> A;
  Eigen::Matrix<double, 9, 1> b;
  for (int k = 0; k < 3; ++k) {
    const PointBearing& c = cs[static_cast<std::size_t>(idx[static_cast<std::size_t>(k)])];
    const Pose& Tbc = T_body_cam[static_cast<std::size_t>(c.slot)];
    const Vec3 o = R_att * Tbc.p();
    const Vec3 d = R_att * (Tbc.q() * c.bearing);
    const Vec3& X = c.p_world;
    const Mat3 D = skew(d);
    A.block<3, 1>(3 * k, 0) = D * Vec3(X.x(), X.y(), 0);
    A.block<3, 1>(3 * k, 1) = D * Vec3(X.y(), -X.x(), 0);
    A.block<3, 3>(3 * k, 2) = -D;
    b.segment<3>(3 * k) = D * (o - Vec3(0, 0, X.z()));
  }
  const Eigen::Matrix<double, 5, 1> z = A.colPivHouseholderQr().solve(b);
  if (!z.allFinite() || std::hypot(z[0], z[1]) < 1e-6) return std::nullopt;
  const double psi = std::atan2(z[1], z[0]);
  Eigen::Vector4d x;
  x[0] = psi;
  x.tail<3>() = rotationAboutZ(psi) * z.tail<3>();
  return x;
}

// The error of a bearing on the plane tangent to it: two components, so that Gauss-Newton
// sees a smooth residual (the angle's own gradient is undefined at zero).
Vec2 tangentError(const PointBearing& c, const Pose& T_world_body, const Pose& T_body_cam,
                  const Eigen::Matrix<double, 3, 2>& basis) {
  const Vec3 p_cam = T_body_cam.inverse() * (T_world_body.inverse() * c.p_world);
  const double n = p_cam.norm();
  if (n < 1e-9) return Vec2::Zero();
  return basis.transpose() * (p_cam / n);
}

Eigen::Matrix<double, 3, 2> tangentBasis(const Vec3& b) {
  const Vec3 a = std::abs(b.x()) < 0.9 ? Vec3::UnitX() : Vec3::UnitY();
  const Vec3 e1 = b.cross(a).normalized();
  Eigen::Matrix<double, 3, 2> B;
  B.col(0) = e1;
  B.col(1) = b.cross(e1);
  return B;
}

// Gauss-Newton on the inliers, numeric Jacobians of the four parameters (a few dozen points:
// cheap), Huber-weighted at the inlier angle.
Eigen::Vector4d refine(const std::vector<PointBearing>& cs, const std::vector<int>& use,
                       const std::vector<Pose>& T_body_cam, const Mat3& R_att, Eigen::Vector4d x, double huber,
                       Eigen::Matrix4d* normal = nullptr) {
  std::vector<Eigen::Matrix<double, 3, 2>> basis;
  basis.reserve(use.size());
  for (int i : use) basis.push_back(tangentBasis(cs[static_cast<std::size_t>(i)].bearing));
  for (int it = 0; it < 8; ++it) {
    Eigen::Matrix4d H = Eigen::Matrix4d::Zero();
    Eigen::Vector4d g = Eigen::Vector4d::Zero();
    for (std::size_t k = 0; k < use.size(); ++k) {
      const PointBearing& c = cs[static_cast<std::size_t>(use[k])];
      const Pose& Tbc = T_body_cam[static_cast<std::size_t>(c.slot)];
      const Vec2 r = tangentError(c, poseOf(x, R_att), Tbc, basis[k]);
      Eigen::Matrix<double, 2, 4> J;
      for (int j = 0; j < 4; ++j) {
        const double h = j == 0 ? 1e-6 : 1e-6 * std::max(1.0, x.tail<3>().norm());
        Eigen::Vector4d xp = x, xm = x;
        xp[j] += h;
        xm[j] -= h;
        J.col(j) =
            (tangentError(c, poseOf(xp, R_att), Tbc, basis[k]) - tangentError(c, poseOf(xm, R_att), Tbc, basis[k])) /
            (2 * h);
      }
      const double e = r.norm();
      const double w = e <= huber ? 1.0 : huber / e;
      H += w * J.transpose() * J;
      g += w * J.transpose() * r;
    }
    if (normal) *normal = H;
    const Eigen::Vector4d dx = H.ldlt().solve(-g);
    if (!dx.allFinite()) break;
    x += dx;
    if (dx.norm() < 1e-10) break;
  }
  return x;
}

// The angle between a bearing and the direction to its point, the point in the camera's frame.
double angleTo(const Vec3& p_cam, const Vec3& bearing) {
  const double n = p_cam.norm();
  if (!(n > 1e-9)) return M_PI;
  return std::acos(std::clamp(p_cam.dot(bearing) / n, -1.0, 1.0));
}

// Every hypothesis of RANSAC counts here: the poses are inverted once, not per point.
int countInliers(const std::vector<PointBearing>& cs, const std::vector<Pose>& T_body_cam, const Pose& T,
                 double max_angle, std::vector<bool>* inlier) {
  int n = 0;
  if (inlier) inlier->assign(cs.size(), false);
  const Pose T_body_world = T.inverse();
  std::vector<Pose> T_cam_body(T_body_cam.size());
  for (std::size_t k = 0; k < T_body_cam.size(); ++k) T_cam_body[k] = T_body_cam[k].inverse();
  for (std::size_t i = 0; i < cs.size(); ++i) {
    const Vec3 p_cam = T_cam_body[static_cast<std::size_t>(cs[i].slot)] * (T_body_world * cs[i].p_world);
    if (angleTo(p_cam, cs[i].bearing) < max_angle) {
      ++n;
      if (inlier) (*inlier)[i] = true;
    }
  }
  return n;
}

}  // namespace

double bearingErrorRad(const PointBearing& c, const Pose& T_world_body, const Pose& T_body_cam) {
  return angleTo(T_body_cam.inverse() * (T_world_body.inverse() * c.p_world), c.bearing);
}

std::optional<AbsolutePose> solveAbsolutePose4Dof(const std::vector<PointBearing>& cs,
                                                  const std::vector<Pose>& T_body_cam, const Quat& attitude,
                                                  const AbsolutePoseOptions& o) {
  const int n = static_cast<int>(cs.size());
  if (n < std::max(3, o.min_inliers)) return std::nullopt;
  for (const auto& c : cs)
    if (c.slot < 0 || c.slot >= static_cast<int>(T_body_cam.size()) || !c.p_world.allFinite() || !c.bearing.allFinite())
      return std::nullopt;
  const Mat3 R_att = attitude.normalized().toRotationMatrix();
  std::uint64_t state = o.seed * 0x9e3779b97f4a7c15ULL + 1;
  auto draw = [&](int m) {
    state = state * 6364136223846793005ULL + 1442695040888963407ULL;
    return static_cast<int>((state >> 33) % static_cast<std::uint64_t>(m));
  };
  int best = 0;
  Eigen::Vector4d best_x = Eigen::Vector4d::Zero();
  for (int it = 0; it < o.iterations; ++it) {
    std::array<int, 3> idx{draw(n), draw(n), draw(n)};
    if (idx[0] == idx[1] || idx[0] == idx[2] || idx[1] == idx[2]) continue;
    const auto x = linearHypothesis(cs, idx, T_body_cam, R_att);
    if (!x) continue;
    const int k = countInliers(cs, T_body_cam, poseOf(*x, R_att), o.inlier_angle_rad, nullptr);
    if (k > best) {
      best = k;
      best_x = *x;
    }
  }
  if (best < std::max(3, o.min_inliers / 2)) return std::nullopt;
  // Refine on the inliers and count again, twice (the refined pose may take in more).
  AbsolutePose out;
  Eigen::Vector4d x = best_x;
  Eigen::Matrix4d normal = Eigen::Matrix4d::Zero();
  for (int round = 0; round < 2; ++round) {
    std::vector<bool> in;
    countInliers(cs, T_body_cam, poseOf(x, R_att), o.inlier_angle_rad, &in);
    std::vector<int> use;
    for (int i = 0; i < n; ++i)
      if (in[static_cast<std::size_t>(i)]) use.push_back(i);
    if (use.size() < 3) return std::nullopt;
    x = refine(cs, use, T_body_cam, R_att, x, o.inlier_angle_rad, &normal);
  }
  out.T_world_body = poseOf(x, R_att);
  out.inliers = countInliers(cs, T_body_cam, out.T_world_body, o.inlier_angle_rad, &out.inlier);
  if (out.inliers < o.min_inliers) return std::nullopt;
  double sq = 0;
  for (int i = 0; i < n; ++i)
    if (out.inlier[static_cast<std::size_t>(i)]) {
      const PointBearing& c = cs[static_cast<std::size_t>(i)];
      sq += std::pow(bearingErrorRad(c, out.T_world_body, T_body_cam[static_cast<std::size_t>(c.slot)]), 2);
    }
  out.rms_angle_rad = std::sqrt(sq / out.inliers);
  // Two tangent components per bearing share the angle's variance.
  const double sigma = std::max(out.rms_angle_rad / std::sqrt(2.0), 0.25 * o.inlier_angle_rad);
  out.information = normal / (sigma * sigma);
  return out;
}

}  // namespace mcvio
