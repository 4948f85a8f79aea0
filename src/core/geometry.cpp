#include "mcvio/core/geometry.hpp"

#include <Eigen/SVD>
#include <cmath>

namespace mcvio {

Mat3 skew(const Vec3& v) {
  Mat3 m;
  m << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return m;
}

Vec3 vee(const Mat3& m) { return 0.5 * Vec3(m(2, 1) - m(1, 2), m(0, 2) - m(2, 0), m(1, 0) - m(0, 1)); }

namespace so3 {

// Below this angle the series expansions are used: their truncation error is below 1e-16.
constexpr double kSmallAngle = 1e-5;

Mat3 exp(const Vec3& phi) { return expQuat(phi).toRotationMatrix(); }

Quat expQuat(const Vec3& phi) {
  const double theta = phi.norm();
  double w, s;  // q = [cos(theta/2), sin(theta/2)/theta * phi]
  if (theta < kSmallAngle) {
    const double t2 = theta * theta;
    w = 1.0 - t2 / 8.0;
    s = 0.5 - t2 / 48.0;
  } else {
    w = std::cos(0.5 * theta);
    s = std::sin(0.5 * theta) / theta;
  }
  return Quat(w, s * phi.x(), s * phi.y(), s * phi.z()).normalized();
}

Vec3 log(const Quat& q_in) {
  Quat q = quat::positiveW(q_in.normalized());
  const Vec3 v = q.vec();
  const double n = v.norm();
  // theta = 2 atan2(|v|, w) is accurate over the whole range, including near pi.
  if (n < kSmallAngle) {
    // 2/w * (1 - n^2/(3 w^2)) series of 2 atan(n/w)/n
    const double w = q.w();
    return (2.0 / w) * (1.0 - n * n / (3.0 * w * w)) * v;
  }
  const double theta = 2.0 * std::atan2(n, q.w());
  return (theta / n) * v;
}

Vec3 log(const Mat3& R) { return log(Quat(R)); }

Mat3 rightJacobian(const Vec3& phi) {
  const double theta = phi.norm();
  const Mat3 K = skew(phi);
  if (theta < kSmallAngle) return Mat3::Identity() - 0.5 * K + K * K / 6.0;
  const double t2 = theta * theta;
  return Mat3::Identity() - (1.0 - std::cos(theta)) / t2 * K + (theta - std::sin(theta)) / (t2 * theta) * K * K;
}

Mat3 rightJacobianInverse(const Vec3& phi) {
  const double theta = phi.norm();
  const Mat3 K = skew(phi);
  if (theta < kSmallAngle) return Mat3::Identity() + 0.5 * K + K * K / 12.0;
  const double t2 = theta * theta;
  const double c = 1.0 / t2 - (1.0 + std::cos(theta)) / (2.0 * theta * std::sin(theta));
  return Mat3::Identity() + 0.5 * K + c * K * K;
}

Mat3 leftJacobian(const Vec3& phi) { return rightJacobian(-phi); }
Mat3 leftJacobianInverse(const Vec3& phi) { return rightJacobianInverse(-phi); }

Mat3 orthonormalize(const Mat3& m) {
  Eigen::JacobiSVD<Mat3> svd(m, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Mat3 R = svd.matrixU() * svd.matrixV().transpose();
  if (R.determinant() < 0) {
    Mat3 U = svd.matrixU();
    U.col(2) *= -1.0;
    R = U * svd.matrixV().transpose();
  }
  return R;
}

}  // namespace so3

namespace quat {

Quat smallAngle(const Vec3& dtheta) {
  const Vec3 h = 0.5 * dtheta;
  return Quat(1.0, h.x(), h.y(), h.z());
}

Eigen::Matrix4d leftMatrix(const Quat& q) {
  // [w -v^T; v w I + [v]x] acting on [w; x; y; z]
  Eigen::Matrix4d m;
  m(0, 0) = q.w();
  m.block<1, 3>(0, 1) = -q.vec().transpose();
  m.block<3, 1>(1, 0) = q.vec();
  m.block<3, 3>(1, 1) = q.w() * Mat3::Identity() + skew(q.vec());
  return m;
}

Eigen::Matrix4d rightMatrix(const Quat& q) {
  Eigen::Matrix4d m;
  m(0, 0) = q.w();
  m.block<1, 3>(0, 1) = -q.vec().transpose();
  m.block<3, 1>(1, 0) = q.vec();
  m.block<3, 3>(1, 1) = q.w() * Mat3::Identity() - skew(q.vec());
  return m;
}

Quat positiveW(const Quat& q) { return q.w() < 0 ? Quat(-q.w(), -q.x(), -q.y(), -q.z()) : q; }

double angularDistance(const Quat& a, const Quat& b) { return so3::log(a.conjugate() * b).norm(); }

}  // namespace quat

Pose Pose::fromMatrix(const Mat4& T) { return Pose(so3::orthonormalize(T.topLeftCorner<3, 3>()), T.topRightCorner<3, 1>()); }

Mat4 Pose::matrix() const {
  Mat4 T = Mat4::Identity();
  T.topLeftCorner<3, 3>() = R();
  T.topRightCorner<3, 1>() = p_;
  return T;
}

Pose Pose::inverse() const {
  const Quat qi = q_.conjugate();
  return {qi, -(qi * p_)};
}

Pose Pose::exp(const Vec6& xi) {
  const Vec3 rho = xi.head<3>();
  const Vec3 phi = xi.tail<3>();
  return {so3::expQuat(phi), so3::leftJacobian(phi) * rho};
}

Vec6 Pose::log() const {
  const Vec3 phi = so3::log(q_);
  Vec6 xi;
  xi.head<3>() = so3::leftJacobianInverse(phi) * p_;
  xi.tail<3>() = phi;
  return xi;
}

Pose interpolate(const Pose& a, const Pose& b, double t) {
  return {a.q().slerp(t, b.q()), (1.0 - t) * a.p() + t * b.p()};
}

}  // namespace mcvio
