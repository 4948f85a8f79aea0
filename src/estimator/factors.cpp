#include "mcvio/estimator/factors.hpp"

#include <ceres/rotation.h>

#include <Eigen/Cholesky>

namespace mcvio {

ceres::Manifold* makePoseManifold() {
  return new ceres::ProductManifold<ceres::EuclideanManifold<3>, ceres::EigenQuaternionManifold>();
}

ImuFactor::ImuFactor(const Preintegration& pre)
    : dp_(pre.deltaP()), dv_(pre.deltaV()), ba0_(pre.biasAccel()), bg0_(pre.biasGyro()), dq_(pre.deltaQ()), dt_(pre.dt()) {
  const Mat15& J = pre.jacobian();
  jp_ba_ = J.block<3, 3>(0, 9);
  jp_bg_ = J.block<3, 3>(0, 12);
  jq_bg_ = J.block<3, 3>(3, 12);
  jv_ba_ = J.block<3, 3>(6, 9);
  jv_bg_ = J.block<3, 3>(6, 12);
  // The bias blocks' covariance grows from zero; a floor keeps the information finite.
  // Whitened by the covariance's own Cholesky factor, cov = L L^T: sqrt_info = L^-1, whose
  // square is the information, without the explicit inverse of a matrix whose variances span
  // ten decades inside an IMU gap (the guessed motion's against the gyro bias's); inverted
  // first, a nearly singular one there factored into weights of 1e19.
  Mat15 cov = pre.covariance();
  for (int k = 0; k < 15; ++k) cov(k, k) = std::max(cov(k, k), 1e-12);
  const Eigen::LLT<Mat15> llt(cov);
  sqrt_info_ = llt.matrixL().solve(Mat15::Identity());
  gravity_ = Vec3(0, 0, -pre.gravityMagnitude());
}

ceres::CostFunction* ImuFactor::create(const Preintegration& pre) {
  return new ceres::AutoDiffCostFunction<ImuFactor, 15, 7, 9, 7, 9>(new ImuFactor(pre));
}

template <typename T>
bool ImuFactor::operator()(const T* pose_i, const T* sb_i, const T* pose_j, const T* sb_j, T* residual) const {
  using V3 = Eigen::Matrix<T, 3, 1>;
  using Q = Eigen::Quaternion<T>;
  const Eigen::Map<const V3> Pi(pose_i), Pj(pose_j), Vi(sb_i), Bai(sb_i + 3), Bgi(sb_i + 6), Vj(sb_j), Baj(sb_j + 3),
      Bgj(sb_j + 6);
  const Eigen::Map<const Q> Qi(pose_i + 3), Qj(pose_j + 3);
  const V3 dba = Bai - ba0_.cast<T>(), dbg = Bgi - bg0_.cast<T>();
  const V3 dp = dp_.cast<T>() + jp_ba_.cast<T>() * dba + jp_bg_.cast<T>() * dbg;
  const V3 dv = dv_.cast<T>() + jv_ba_.cast<T>() * dba + jv_bg_.cast<T>() * dbg;
  // dq * Exp(J_q_bg dbg)
  const V3 phi = jq_bg_.cast<T>() * dbg;
  T cq[4];  // w x y z
  ceres::AngleAxisToQuaternion(phi.data(), cq);
  const Q dq = dq_.cast<T>() * Q(cq[0], cq[1], cq[2], cq[3]);
  const T t(dt_);
  const Q Qi_inv = Qi.conjugate();
  Eigen::Matrix<T, 15, 1> r;
  r.template segment<3>(0) = Qi_inv * (Pj - Pi - Vi * t - T(0.5) * gravity_.cast<T>() * t * t) - dp;
  const Q e = dq.conjugate() * (Qi_inv * Qj);
  const T qe[4] = {e.w(), e.x(), e.y(), e.z()};
  T aa[3];
  ceres::QuaternionToAngleAxis(qe, aa);
  r.template segment<3>(3) = V3(aa[0], aa[1], aa[2]);
  r.template segment<3>(6) = Qi_inv * (Vj - Vi - gravity_.cast<T>() * t) - dv;
  r.template segment<3>(9) = Baj - Bai;
  r.template segment<3>(12) = Bgj - Bgi;
  Eigen::Map<Eigen::Matrix<T, 15, 1>> out(residual);
  out = sqrt_info_.cast<T>() * r;
  return true;
}

Eigen::Matrix<double, 3, 2> BearingFactor::tangentBasis(const Vec3& b) {
  const Vec3 n = b.normalized();
  // Any vector not parallel to n: the axis of its smallest component.
  int k;
  n.cwiseAbs().minCoeff(&k);
  const Vec3 a = n.cross(Vec3::Unit(k)).normalized();
  Eigen::Matrix<double, 3, 2> B;
  B.col(0) = a;
  B.col(1) = n.cross(a);
  return B;
}

BearingFactor::BearingFactor(const Vec3& host, const Vec3& target, double w, const BearingTiming& ht,
                             const BearingTiming& tt)
    : host_(host.normalized()),
      target_(target.normalized()),
      host_timing_(ht),
      target_timing_(tt),
      basis_(tangentBasis(target)),
      weight_(w) {}

template <typename T>
bool BearingFactor::operator()(const T* pose_h, const T* pose_t, const T* ext, const T* inv_depth, const T* td,
                               T* residual) const {
  using V3 = Eigen::Matrix<T, 3, 1>;
  using Q = Eigen::Quaternion<T>;
  const Eigen::Map<const V3> Ph(pose_h), Pt(pose_t), Pbc(ext);
  const Eigen::Map<const Q> Qh(pose_h + 3), Qt(pose_t + 3), Qbc(ext + 3);
  const V3 bh = host_.cast<T>() - (T(host_timing_.dt0) + td[0]) * host_timing_.velocity.cast<T>();
  const V3 bt = target_.cast<T>() - (T(target_timing_.dt0) + td[0]) * target_timing_.velocity.cast<T>();
  // Feature in the host camera -> host body -> world -> target body -> target camera.
  const V3 x_ch = bh / inv_depth[0];
  const V3 x_w = Qh * (Qbc * x_ch + Pbc) + Ph;
  const V3 x_bt = Qt.conjugate() * (x_w - Pt);
  const V3 x_ct = Qbc.conjugate() * (x_bt - Pbc);
  const V3 pred = x_ct / x_ct.norm();
  const Eigen::Matrix<T, 2, 1> r = basis_.transpose().cast<T>() * (pred - bt);
  residual[0] = T(weight_) * r[0];
  residual[1] = T(weight_) * r[1];
  return true;
}

namespace {

// An ambient (x y z w) Jacobian from one with respect to a right-multiplied rotation vector
// (q * Exp(theta)): J_theta * 4 P^T with P = d(q * [theta/2, 1])/d theta, whose columns are
// orthogonal to q with P^T P = I/4. It acts correctly on every direction tangent to the unit
// sphere at q, whatever parametrisation of that tangent space the manifold uses.
template <int R>
void toQuatAmbient(const Eigen::Matrix<double, R, 3>& j_theta, const Quat& q, double* out_cols, int stride) {
  Eigen::Matrix<double, 4, 3> P;
  P.topRows<3>() = 0.5 * (q.w() * Mat3::Identity() + skew(q.vec()));
  P.row(3) = -0.5 * q.vec().transpose();
  const Eigen::Matrix<double, R, 4> ja = 4.0 * j_theta * P.transpose();
  for (int r = 0; r < R; ++r)
    for (int c = 0; c < 4; ++c) out_cols[r * stride + c] = ja(r, c);
}

}  // namespace

bool BearingFactor::Evaluate(double const* const* params, double* residuals, double** jacobians) const {
  const Eigen::Map<const Vec3> Ph(params[0]), Pt(params[1]), Pbc(params[2]);
  const Eigen::Map<const Quat> Qh(params[0] + 3), Qt(params[1] + 3), Qbc(params[2] + 3);
  const double lambda = params[3][0], td = params[4][0];
  const Vec3 bh = host_ - (host_timing_.dt0 + td) * host_timing_.velocity;
  const Vec3 bt = target_ - (target_timing_.dt0 + td) * target_timing_.velocity;
  const Mat3 Rh = Qh.toRotationMatrix(), Rt = Qt.toRotationMatrix(), Rbc = Qbc.toRotationMatrix();
  const Vec3 x_ch = bh / lambda;
  const Vec3 x_bh = Rbc * x_ch + Pbc;
  const Vec3 x_w = Rh * x_bh + Ph;
  const Vec3 x_bt = Rt.transpose() * (x_w - Pt);
  const Vec3 x_ct = Rbc.transpose() * (x_bt - Pbc);
  const double n = x_ct.norm();
  const Vec3 pred = x_ct / n;
  Eigen::Map<Eigen::Vector2d> res(residuals);
  res = weight_ * basis_.transpose() * (pred - bt);
  if (!jacobians) return true;
  // d r / d x_ct, then the chain through each block (rotations perturbed on the right).
  const Eigen::Matrix<double, 2, 3> A = weight_ * basis_.transpose() * (Mat3::Identity() - pred * pred.transpose()) / n;
  const Mat3 Rct_w = Rbc.transpose() * Rt.transpose();  // d x_ct / d x_w
  const Eigen::Matrix<double, 2, 3> Aw = A * Rct_w;
  using J27 = Eigen::Matrix<double, 2, 7, Eigen::RowMajor>;
  if (jacobians[0]) {
    J27 J = J27::Zero();
    J.leftCols<3>() = Aw;
    const Eigen::Matrix<double, 2, 3> jt = -Aw * Rh * skew(x_bh);
    Eigen::Map<J27> out(jacobians[0]);
    out = J;
    toQuatAmbient<2>(jt, Qh, jacobians[0] + 3, 7);
  }
  if (jacobians[1]) {
    J27 J = J27::Zero();
    J.leftCols<3>() = -Aw;
    const Eigen::Matrix<double, 2, 3> jt = A * Rbc.transpose() * skew(x_bt);
    Eigen::Map<J27> out(jacobians[1]);
    out = J;
    toQuatAmbient<2>(jt, Qt, jacobians[1] + 3, 7);
  }
  const Mat3 M = Rct_w * Rh * Rbc;  // d x_ct / d x_ch
  if (jacobians[2]) {
    J27 J = J27::Zero();
    J.leftCols<3>() = A * (Rct_w * Rh - Rbc.transpose());
    const Eigen::Matrix<double, 2, 3> jt = A * (-M * skew(x_ch) + skew(x_ct));
    Eigen::Map<J27> out(jacobians[2]);
    out = J;
    toQuatAmbient<2>(jt, Qbc, jacobians[2] + 3, 7);
  }
  if (jacobians[3]) {
    const Eigen::Vector2d j = A * M * (-bh / (lambda * lambda));
    jacobians[3][0] = j[0];
    jacobians[3][1] = j[1];
  }
  if (jacobians[4]) {
    const Eigen::Vector2d j = A * M * (-host_timing_.velocity / lambda) + weight_ * basis_.transpose() * target_timing_.velocity;
    jacobians[4][0] = j[0];
    jacobians[4][1] = j[1];
  }
  return true;
}

template bool BearingFactor::operator()<double>(const double*, const double*, const double*, const double*,
                                               const double*, double*) const;
template bool BearingFactor::operator()<ceres::Jet<double, 23>>(
    const ceres::Jet<double, 23>*, const ceres::Jet<double, 23>*, const ceres::Jet<double, 23>*,
    const ceres::Jet<double, 23>*, const ceres::Jet<double, 23>*, ceres::Jet<double, 23>*) const;

StatePriorFactor::StatePriorFactor(const Pose& pose, const Vec3& v, const Vec3& ba, const Vec3& bg, const Vec15& sigmas)
    : p_(pose.p()), v_(v), ba_(ba), bg_(bg), q_(pose.q()), inv_sigma_(sigmas.cwiseInverse()) {}

ceres::CostFunction* StatePriorFactor::create(const Pose& pose, const Vec3& v, const Vec3& ba, const Vec3& bg,
                                              const Vec15& sigmas) {
  return new ceres::AutoDiffCostFunction<StatePriorFactor, 15, 7, 9>(new StatePriorFactor(pose, v, ba, bg, sigmas));
}

template <typename T>
bool StatePriorFactor::operator()(const T* pose, const T* sb, T* residual) const {
  using V3 = Eigen::Matrix<T, 3, 1>;
  const Eigen::Map<const V3> P(pose), V(sb), Ba(sb + 3), Bg(sb + 6);
  const Eigen::Map<const Eigen::Quaternion<T>> Q(pose + 3);
  // The rotation's error in the world frame: its x and y are the tilt, z the yaw, whichever
  // way the IMU is mounted (EuRoC's has x up, and a body-frame error fixed its yaw's sigma on a
  // tilt).
  const Eigen::Quaternion<T> e = Q * q_.conjugate().cast<T>();
  const T qe[4] = {e.w(), e.x(), e.y(), e.z()};
  T aa[3];
  ceres::QuaternionToAngleAxis(qe, aa);
  Eigen::Matrix<T, 15, 1> r;
  r.template segment<3>(0) = P - p_.cast<T>();
  r.template segment<3>(3) = V3(aa[0], aa[1], aa[2]);
  r.template segment<3>(6) = V - v_.cast<T>();
  r.template segment<3>(9) = Ba - ba_.cast<T>();
  r.template segment<3>(12) = Bg - bg_.cast<T>();
  for (int k = 0; k < 15; ++k) residual[k] = r[k] * T(inv_sigma_[k]);
  return true;
}

}  // namespace mcvio
