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
  Mat15 cov = pre.covariance();
  for (int k = 0; k < 15; ++k) cov(k, k) = std::max(cov(k, k), 1e-12);
  const Mat15 info = cov.inverse();
  sqrt_info_ = Eigen::LLT<Mat15>(info).matrixL().transpose();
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

BearingFactor::BearingFactor(const Vec3& host, const Vec3& target, double w)
    : host_(host.normalized()), target_(target.normalized()), basis_(tangentBasis(target)), weight_(w) {}

ceres::CostFunction* BearingFactor::create(const Vec3& host, const Vec3& target, double w) {
  return new ceres::AutoDiffCostFunction<BearingFactor, 2, 7, 7, 7, 1>(new BearingFactor(host, target, w));
}

template <typename T>
bool BearingFactor::operator()(const T* pose_h, const T* pose_t, const T* ext, const T* inv_depth, T* residual) const {
  using V3 = Eigen::Matrix<T, 3, 1>;
  using Q = Eigen::Quaternion<T>;
  const Eigen::Map<const V3> Ph(pose_h), Pt(pose_t), Pbc(ext);
  const Eigen::Map<const Q> Qh(pose_h + 3), Qt(pose_t + 3), Qbc(ext + 3);
  // Feature in the host camera -> host body -> world -> target body -> target camera.
  const V3 x_ch = host_.cast<T>() / inv_depth[0];
  const V3 x_w = Qh * (Qbc * x_ch + Pbc) + Ph;
  const V3 x_bt = Qt.conjugate() * (x_w - Pt);
  const V3 x_ct = Qbc.conjugate() * (x_bt - Pbc);
  const V3 pred = x_ct / x_ct.norm();
  const Eigen::Matrix<T, 2, 1> r = basis_.transpose().cast<T>() * (pred - target_.cast<T>());
  residual[0] = T(weight_) * r[0];
  residual[1] = T(weight_) * r[1];
  return true;
}

}  // namespace mcvio
