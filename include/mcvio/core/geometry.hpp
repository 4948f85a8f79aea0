#pragma once
// SO(3) and SE(3) on Eigen. Conventions: Hamilton quaternions in Eigen order, rotation vectors
// in radians, and perturbations on the right unless a name says "left":
//   R(phi + dphi) ~= R(phi) * Exp(Jr(phi) * dphi),   Exp(phi + dphi) ~= Exp(Jl(phi) dphi) Exp(phi).
// Pose names say which frames they map: T_world_body maps body coordinates into world.
#include <Eigen/Core>
#include <Eigen/Geometry>

namespace mcvio {

using Vec2 = Eigen::Vector2d;
using Vec3 = Eigen::Vector3d;
using Vec4 = Eigen::Vector4d;
using Vec6 = Eigen::Matrix<double, 6, 1>;
using Mat3 = Eigen::Matrix3d;
using Mat4 = Eigen::Matrix4d;
using Mat6 = Eigen::Matrix<double, 6, 6>;
using Mat23 = Eigen::Matrix<double, 2, 3>;
using Quat = Eigen::Quaterniond;

/// [v]x such that skew(a) * b == a.cross(b).
Mat3 skew(const Vec3& v);
/// Inverse of skew() on the antisymmetric part.
Vec3 vee(const Mat3& m);

namespace so3 {
/// Rotation matrix of a rotation vector (Rodrigues), exact near zero.
Mat3 exp(const Vec3& phi);
Quat expQuat(const Vec3& phi);
/// Rotation vector of a rotation, |phi| <= pi; robust near 0 and pi.
Vec3 log(const Mat3& R);
Vec3 log(const Quat& q);
/// Right Jacobian Jr(phi) and its inverse; Jl(phi) = Jr(-phi).
Mat3 rightJacobian(const Vec3& phi);
Mat3 rightJacobianInverse(const Vec3& phi);
Mat3 leftJacobian(const Vec3& phi);
Mat3 leftJacobianInverse(const Vec3& phi);
/// Nearest rotation matrix (SVD), for matrices read from files.
Mat3 orthonormalize(const Mat3& m);
}  // namespace so3

/// Quaternion helpers.
namespace quat {
/// First-order quaternion of a small rotation vector (unnormalised), as in preintegration.
Quat smallAngle(const Vec3& dtheta);
/// Matrices L(q), R(q) with (q ⊗ p).coeffs_wxyz = L(q) p_wxyz = R(p) q_wxyz.
Eigen::Matrix4d leftMatrix(const Quat& q);
Eigen::Matrix4d rightMatrix(const Quat& q);
/// Same rotation with w >= 0.
Quat positiveW(const Quat& q);
/// Angle between two rotations in radians.
double angularDistance(const Quat& a, const Quat& b);
}  // namespace quat

/// Rigid transform T = [R p; 0 1]; maps points of frame B into frame A for T_A_B.
class Pose {
 public:
  Pose() : q_(Quat::Identity()), p_(Vec3::Zero()) {}
  Pose(const Quat& q, const Vec3& p) : q_(q.normalized()), p_(p) {}
  Pose(const Mat3& R, const Vec3& p) : q_(Quat(R).normalized()), p_(p) {}
  static Pose identity() { return {}; }
  /// From a 4x4 homogeneous matrix; the rotation block is re-orthonormalised.
  static Pose fromMatrix(const Mat4& T);

  const Quat& q() const { return q_; }
  const Vec3& p() const { return p_; }
  Mat3 R() const { return q_.toRotationMatrix(); }
  Mat4 matrix() const;

  Pose inverse() const;
  Pose operator*(const Pose& other) const { return {q_ * other.q_, q_ * other.p_ + p_}; }
  Vec3 operator*(const Vec3& point) const { return q_ * point + p_; }

  /// se(3) exponential, tangent ordered [rho (translation); phi (rotation)].
  static Pose exp(const Vec6& xi);
  Vec6 log() const;

 private:
  Quat q_;
  Vec3 p_;
};

/// Geodesic interpolation on SE(3)'s product manifold: slerp for rotation, lerp for position.
/// t = 0 gives a, t = 1 gives b.
Pose interpolate(const Pose& a, const Pose& b, double t);

}  // namespace mcvio
