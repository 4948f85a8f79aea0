#pragma once
// IMU preintegration between two frames (Forster et al. 2017; VINS-Mono's midpoint form):
// the relative motion (delta p, delta q, delta v) in the first frame's body frame, its
// Jacobians with respect to the biases, and its covariance propagated from the noise
// densities. Error state order: [p(0..2), theta(3..5), v(6..8), b_a(9..11), b_g(12..14)].
//
// Discretisation (the same as the simulator's, docs/simulator.md): a sample's white noise
// has variance sigma^2 / dt, a bias random-walk step over dt has variance sigma_w^2 dt; the
// propagation accounts for the midpoint rule sharing samples between steps (see step()).
#include <Eigen/Core>
#include <vector>

#include "mcvio/core/geometry.hpp"
#include "mcvio/core/sensor.hpp"
#include "mcvio/io/config.hpp"

namespace mcvio {

using Mat15 = Eigen::Matrix<double, 15, 15>;
using Vec15 = Eigen::Matrix<double, 15, 1>;

class Preintegration {
 public:
  /// Starts at the first sample (its time is the interval's start), with the bias estimates
  /// the integration linearises about.
  Preintegration(const ImuSample& first, const Vec3& bias_accel, const Vec3& bias_gyro, const ImuConfig& noise);

  /// Adds the next sample (midpoint rule between the previous sample and this one).
  /// `uncovered`: the step to it bridges a stretch without raw samples (an IMU gap; see
  /// uncoveredSteps): its motion is a guess, so it carries the unknown motion's noise
  /// (kUnknownAccelDensity, kUnknownGyroDensity) on top of the sensor's, and the factor built on
  /// this interval leaves the motion to vision.
  void add(const ImuSample& s, bool uncovered = false);
  /// White-noise densities of the motion an IMU gap hides, against the interpolated or held
  /// samples that stand in for it: over a 0.3 s gap 1.1 m/s of velocity and 16 deg of
  /// rotation at one sigma, about a handheld rig's or a drone's changes in that time, and
  /// hundreds of times what a 1 px bearing on a landmark constrains.
  static constexpr double kUnknownAccelDensity = 2.0;  ///< [m/s^2/sqrt(Hz)]
  static constexpr double kUnknownGyroDensity = 0.5;   ///< [rad/s/sqrt(Hz)]
  static constexpr double kMaxUncoveredStepS = 0.005;  ///< a gap is integrated in steps of at most this
  /// Integrates everything again about new bias estimates (when they moved too far for the
  /// first-order correction to hold).
  void repropagate(const Vec3& bias_accel, const Vec3& bias_gyro);

  double dt() const { return sum_dt_; }
  /// Seconds of the interval in uncovered steps (0 for an interval the IMU covers).
  double uncoveredTime() const { return uncovered_dt_; }
  const Vec3& deltaP() const { return dp_; }
  const Quat& deltaQ() const { return dq_; }
  const Vec3& deltaV() const { return dv_; }
  const Mat15& jacobian() const { return jacobian_; }
  const Mat15& covariance() const { return covariance_; }
  const Vec3& biasAccel() const { return ba_; }
  const Vec3& biasGyro() const { return bg_; }
  double gravityMagnitude() const { return noise_.gravity_magnitude; }
  /// The noise model it was integrated with.
  const ImuConfig& noise() const { return noise_; }

  /// First-order bias correction of the deltas for other bias estimates.
  void corrected(const Vec3& ba, const Vec3& bg, Vec3& dp, Quat& dq, Vec3& dv) const;
  /// Whether the bias estimate moved so far from the linearisation point that the
  /// deltas should be repropagated (|d b_a| > 0.1 m/s^2 or |d b_g| > 0.01 rad/s).
  bool needsRepropagation(const Vec3& ba, const Vec3& bg) const;

  /// The 15-dim residual of states i and j (world frame, gravity_world = (0, 0, -|g|)).
  Vec15 residual(const Vec3& Pi, const Quat& Qi, const Vec3& Vi, const Vec3& Bai, const Vec3& Bgi, const Vec3& Pj,
                 const Quat& Qj, const Vec3& Vj, const Vec3& Baj, const Vec3& Bgj) const;

  /// Predicted state j from state i (biases held), for propagation between optimisations.
  void predict(const Vec3& Pi, const Quat& Qi, const Vec3& Vi, Vec3& Pj, Quat& Qj, Vec3& Vj) const;

  const std::vector<ImuSample>& samples() const { return samples_; }
  /// Per step (samples()[k] to [k + 1]): whether it was added as uncovered.
  const std::vector<bool>& uncoveredSteps() const { return uncovered_; }

 private:
  void step(const ImuSample& a, const ImuSample& b, bool uncovered);       // cuts a gap into short steps
  void integrate(const ImuSample& a, const ImuSample& b, bool uncovered);  // one midpoint step
  ImuConfig noise_;
  Vec3 gravity_;
  Vec3 ba_, bg_;
  std::vector<ImuSample> samples_;
  std::vector<bool> uncovered_;
  double sum_dt_ = 0, uncovered_dt_ = 0;
  Vec3 dp_ = Vec3::Zero(), dv_ = Vec3::Zero();
  Quat dq_ = Quat::Identity();
  Mat15 jacobian_ = Mat15::Identity(), covariance_ = Mat15::Zero();
};

}  // namespace mcvio
