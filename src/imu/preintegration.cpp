#include "mcvio/imu/preintegration.hpp"

#include "mcvio/core/error.hpp"
#include "mcvio/imu/imu_interval.hpp"

namespace mcvio {

namespace {
constexpr int P = 0, R = 3, V = 6, BA = 9, BG = 12;

// One step's error-state transition: F = I but for these 3 x 3 blocks (row, column), the bias
// rows being the identity. F X by the blocks is a third of the dense product's
// multiplications, in 3 x 3 by 3 x 15 products that Eigen evaluates in place, where dense
// 15 x 15 products go through its general blocked product: a frame's 10 steps 27.5 -> 12.7 us
// (docs/benchmarks.md, single steps).
struct Transition {
  Mat3 pr, pba, pbg, rr, rbg, vr, vba, vbg;
  double dt = 0;  // the (P, V) block: dt I

  Mat15 times(const Mat15& X) const {
    const auto r = [&X](int k) { return X.middleRows<3>(k); };
    Mat15 Y;
    Y.middleRows<3>(P) = r(P) + pr.lazyProduct(r(R)) + dt * r(V) + pba.lazyProduct(r(BA)) + pbg.lazyProduct(r(BG));
    Y.middleRows<3>(R) = rr.lazyProduct(r(R)) + rbg.lazyProduct(r(BG));
    Y.middleRows<3>(V) = vr.lazyProduct(r(R)) + r(V) + vba.lazyProduct(r(BA)) + vbg.lazyProduct(r(BG));
    Y.middleRows<3>(BA) = r(BA);
    Y.middleRows<3>(BG) = r(BG);
    return Y;
  }
};
}  // namespace

Preintegration::Preintegration(const ImuSample& first, const Vec3& ba, const Vec3& bg, const ImuConfig& noise)
    : noise_(noise), gravity_(0, 0, -noise.gravity_magnitude), ba_(ba), bg_(bg) {
  samples_.push_back(first);
}

void Preintegration::add(const ImuSample& s, bool uncovered) {
  if (s.t <= samples_.back().t)
    throw Error(atTime("imu", s.t), "sample is not after the previous one (" + formatSeconds(samples_.back().t) + " s)");
  step(samples_.back(), s, uncovered);
  samples_.push_back(s);
  uncovered_.push_back(uncovered);
}

void Preintegration::repropagate(const Vec3& ba, const Vec3& bg) {
  ba_ = ba;
  bg_ = bg;
  sum_dt_ = uncovered_dt_ = 0;
  dp_.setZero();
  dv_.setZero();
  dq_.setIdentity();
  jacobian_.setIdentity();
  covariance_.setZero();
  for (std::size_t i = 1; i < samples_.size(); ++i) step(samples_[i - 1], samples_[i], uncovered_[i - 1]);
}

void Preintegration::step(const ImuSample& s0, const ImuSample& s1, bool uncovered) {
  // A step across a gap is cut into steps of at most kMaxUncoveredStepS between the
  // interpolated samples: as one midpoint step its position and velocity noise would both come
  // from the same two samples, fully correlated, and the covariance singular (the continuous
  // model's correlation is 0.87).
  const Timestamp span = s1.t - s0.t, max_step = fromSeconds(kMaxUncoveredStepS);
  if (uncovered && span > max_step) {
    const Timestamp n = (span + max_step - 1) / max_step;  // in integer time: a gap cut by frames gets the same steps
    ImuSample a = s0;
    for (Timestamp k = 1; k <= n; ++k) {
      const ImuSample b = k == n ? s1 : interpolateImu(s0, s1, s0.t + span * k / n);
      integrate(a, b, true);
      a = b;
    }
    return;
  }
  integrate(s0, s1, uncovered);
}

void Preintegration::integrate(const ImuSample& s0, const ImuSample& s1, bool uncovered) {
  const double dt = toSeconds(s1.t - s0.t);
  const Vec3 a0 = s0.accel - ba_, a1 = s1.accel - ba_;
  const Vec3 w = 0.5 * (s0.gyro + s1.gyro) - bg_;
  const Mat3 R0 = dq_.toRotationMatrix();
  const Quat q1 = (dq_ * so3::expQuat(w * dt)).normalized();
  const Mat3 R1 = q1.toRotationMatrix();
  const Vec3 acc = 0.5 * (R0 * a0 + R1 * a1);  // midpoint, in the interval's first body frame

  // Error-state transition F and noise input G of this step (midpoint), linearised here. F
  // is the identity but for the blocks of `Transition`; G's measurement part is its first
  // nine rows and twelve columns, its bias part the identity.
  const Mat3 I = Mat3::Identity();
  const Mat3 A0x = skew(a0), A1x = skew(a1);
  const Mat3 Rw = so3::exp(-w * dt);  // d(theta_1)/d(theta_0): the step's rotation, transposed
  const double dt2 = dt * dt;
  Transition F;
  F.dt = dt;
  F.pr = -0.25 * R0 * A0x * dt2 - 0.25 * R1 * A1x * Rw * dt2;
  F.pba = -0.25 * (R0 + R1) * dt2;
  F.pbg = 0.25 * R1 * A1x * dt2 * dt;
  F.rr = Rw;
  F.rbg = -so3::rightJacobian(w * dt) * dt;
  F.vr = -0.5 * R0 * A0x * dt - 0.5 * R1 * A1x * Rw * dt;
  F.vba = -0.5 * (R0 + R1) * dt;
  F.vbg = 0.5 * R1 * A1x * dt2;
  // Noise inputs [n_a0, n_g0, n_a1, n_g1] of the rows P, R, V (w_ba, w_bg drive the biases).
  Eigen::Matrix<double, 9, 12> G = Eigen::Matrix<double, 9, 12>::Zero();
  G.block<3, 3>(P, 0) = 0.25 * R0 * dt2;
  G.block<3, 3>(P, 3) = -0.125 * R1 * A1x * dt2 * dt;
  G.block<3, 3>(P, 6) = 0.25 * R1 * dt2;
  G.block<3, 3>(P, 9) = G.block<3, 3>(P, 3);
  G.block<3, 3>(R, 3) = 0.5 * I * dt;
  G.block<3, 3>(R, 9) = 0.5 * I * dt;
  G.block<3, 3>(V, 0) = 0.5 * R0 * dt;
  G.block<3, 3>(V, 3) = -0.25 * R1 * A1x * dt2;
  G.block<3, 3>(V, 6) = 0.5 * R1 * dt;
  G.block<3, 3>(V, 9) = G.block<3, 3>(V, 3);
  // Each of the two samples of a step enters at half weight; giving each the variance
  // 2 sigma^2 / dt makes the step's mean measurement carry sigma^2 / dt, so that the
  // integrated noise grows as sigma^2 T, as continuous white noise does (per-sample
  // sigma^2 / dt would halve it: the midpoint steps share samples). Checked by Monte Carlo.
  // An uncovered step adds the unknown motion's density, so that the guess over a gap grows
  // as sigma^2 T however the gap's time is cut into steps (by the frames in it).
  Eigen::Matrix<double, 12, 1> q;
  const double qa = noise_.accel_noise_density * noise_.accel_noise_density +
                    (uncovered ? kUnknownAccelDensity * kUnknownAccelDensity : 0.0);
  const double qg = noise_.gyro_noise_density * noise_.gyro_noise_density +
                    (uncovered ? kUnknownGyroDensity * kUnknownGyroDensity : 0.0);
  const double na = 2.0 * qa / dt, ng = 2.0 * qg / dt;
  const double wa = noise_.accel_random_walk * noise_.accel_random_walk * dt;
  const double wg = noise_.gyro_random_walk * noise_.gyro_random_walk * dt;
  q << na, na, na, ng, ng, ng, na, na, na, ng, ng, ng;

  dp_ += dv_ * dt + 0.5 * acc * dt2;
  dv_ += acc * dt;
  dq_ = q1;
  sum_dt_ += dt;
  if (uncovered) uncovered_dt_ += dt;
  jacobian_ = F.times(jacobian_);
  // F C F^T as F (F C)^T, C being symmetric; then G Q G^T.
  const Mat15 FC = F.times(covariance_);
  covariance_ = F.times(FC.transpose());
  covariance_.topLeftCorner<9, 9>() += (G * q.asDiagonal()).lazyProduct(G.transpose());
  covariance_.block<3, 3>(BA, BA).diagonal().array() += wa;
  covariance_.block<3, 3>(BG, BG).diagonal().array() += wg;
}

void Preintegration::corrected(const Vec3& ba, const Vec3& bg, Vec3& dp, Quat& dq, Vec3& dv) const {
  const Vec3 dba = ba - ba_, dbg = bg - bg_;
  dp = dp_ + jacobian_.block<3, 3>(P, BA) * dba + jacobian_.block<3, 3>(P, BG) * dbg;
  dv = dv_ + jacobian_.block<3, 3>(V, BA) * dba + jacobian_.block<3, 3>(V, BG) * dbg;
  dq = (dq_ * so3::expQuat(jacobian_.block<3, 3>(R, BG) * dbg)).normalized();
}

bool Preintegration::needsRepropagation(const Vec3& ba, const Vec3& bg) const {
  return (ba - ba_).norm() > 0.1 || (bg - bg_).norm() > 0.01;
}

Vec15 Preintegration::residual(const Vec3& Pi, const Quat& Qi, const Vec3& Vi, const Vec3& Bai, const Vec3& Bgi,
                               const Vec3& Pj, const Quat& Qj, const Vec3& Vj, const Vec3& Baj, const Vec3& Bgj) const {
  Vec3 dp, dv;
  Quat dq;
  corrected(Bai, Bgi, dp, dq, dv);
  const double T = sum_dt_;
  const Quat Qi_inv = Qi.conjugate();
  Vec15 r;
  r.segment<3>(P) = Qi_inv * (Pj - Pi - Vi * T - 0.5 * gravity_ * T * T) - dp;
  r.segment<3>(R) = so3::log(dq.conjugate() * (Qi_inv * Qj));
  r.segment<3>(V) = Qi_inv * (Vj - Vi - gravity_ * T) - dv;
  r.segment<3>(BA) = Baj - Bai;
  r.segment<3>(BG) = Bgj - Bgi;
  return r;
}

void Preintegration::predict(const Vec3& Pi, const Quat& Qi, const Vec3& Vi, Vec3& Pj, Quat& Qj, Vec3& Vj) const {
  const double T = sum_dt_;
  Pj = Pi + Vi * T + 0.5 * gravity_ * T * T + Qi * dp_;
  Vj = Vi + gravity_ * T + Qi * dv_;
  Qj = (Qi * dq_).normalized();
}

}  // namespace mcvio
