#pragma once
// Ceres factors of the sliding window (Ceres 2.1, Manifold API). Parameter blocks:
//   pose        [p_world_body (3), q_world_body (4, Eigen order x y z w)]  manifold: R^3 x SO(3)
//   speed_bias  [v_world (3), b_a (3), b_g (3)]
//   extrinsic   [p_body_cam (3), q_body_cam (4)]                           manifold: R^3 x SO(3)
//   inverse depth (1) of a feature along its bearing in its first (host) camera frame
// Residuals are templated and differentiated automatically, so their Jacobians are exact;
// the tests check them against numeric differentiation on the manifolds.
#include <ceres/ceres.h>

#include "mcvio/imu/preintegration.hpp"

namespace mcvio {

/// R^3 x SO(3) for the 7-number pose and extrinsic blocks.
ceres::Manifold* makePoseManifold();

/// IMU factor: the 15-dim preintegration residual whitened by its covariance.
class ImuFactor {
 public:
  explicit ImuFactor(const Preintegration& pre);
  static ceres::CostFunction* create(const Preintegration& pre);

  template <typename T>
  bool operator()(const T* pose_i, const T* sb_i, const T* pose_j, const T* sb_j, T* residual) const;

 private:
  Vec3 dp_, dv_, ba0_, bg0_, gravity_;
  Quat dq_;
  Mat3 jp_ba_, jp_bg_, jq_bg_, jv_ba_, jv_bg_;
  double dt_;
  Mat15 sqrt_info_;
};

/// Time-offset data of one bearing observation: the image was taken at state time + dt0 +
/// td (td: the camera's time-offset block), and the bearing moves at `velocity` [1/s]; the
/// bearing at the state's time is b - (dt0 + td) * velocity (VINS-Fusion's model on the sphere).
struct BearingTiming {
  double dt0 = 0.0;
  Vec3 velocity = Vec3::Zero();
};

/// Visual factor between the host frame (where the feature's inverse depth lives) and a
/// target frame of the same camera: the predicted bearing's difference from the observed
/// one, on the tangent plane of the observed bearing (so any field of view works),
/// scaled by `sqrt_weight` = focal / pixel sigma * sqrt(camera weight alpha).
/// Parameter blocks: pose_host (7), pose_target (7), extrinsic (7), inverse depth (1),
/// time offset (1). Jacobians are analytic (the window's hot loop); `evaluate` is the same
/// residual as a template for the automatic-differentiation reference in the tests.
class BearingFactor final : public ceres::SizedCostFunction<2, 7, 7, 7, 1, 1> {
 public:
  BearingFactor(const Vec3& bearing_host, const Vec3& bearing_target, double sqrt_weight,
                const BearingTiming& host_timing = {}, const BearingTiming& target_timing = {});

  bool Evaluate(double const* const* params, double* residuals, double** jacobians) const override;

  template <typename T>
  bool operator()(const T* pose_host, const T* pose_target, const T* extrinsic, const T* inv_depth, const T* td,
                  T* residual) const;

  /// Two unit vectors spanning the tangent plane of `b`.
  static Eigen::Matrix<double, 3, 2> tangentBasis(const Vec3& b);

 private:
  Vec3 host_, target_;
  BearingTiming host_timing_, target_timing_;
  Eigen::Matrix<double, 3, 2> basis_;
  double weight_;
};

/// Prior on one frame's pose, velocity and biases (the gauge and the biases of a
/// ground-truth or static initialisation): residual sqrt_info * [dp, dtheta, dv, dba, dbg],
/// dtheta the rotation's error in the world frame (x, y: tilt; z: yaw).
class StatePriorFactor {
 public:
  StatePriorFactor(const Pose& pose, const Vec3& v, const Vec3& ba, const Vec3& bg, const Vec15& sigmas);
  static ceres::CostFunction* create(const Pose& pose, const Vec3& v, const Vec3& ba, const Vec3& bg,
                                     const Vec15& sigmas);
  template <typename T>
  bool operator()(const T* pose, const T* sb, T* residual) const;

 private:
  Vec3 p_, v_, ba_, bg_;
  Quat q_;
  Vec15 inv_sigma_;
};

/// Zero velocity (a rig at rest): residual v / sigma on a speed-bias block.
class ZeroVelocityFactor {
 public:
  explicit ZeroVelocityFactor(double sigma) : inv_sigma_(1.0 / sigma) {}
  static ceres::CostFunction* create(double sigma) {
    return new ceres::AutoDiffCostFunction<ZeroVelocityFactor, 3, 9>(new ZeroVelocityFactor(sigma));
  }
  template <typename T>
  bool operator()(const T* sb, T* r) const {
    for (int k = 0; k < 3; ++k) r[k] = sb[k] * T(inv_sigma_);
    return true;
  }

 private:
  double inv_sigma_;
};

}  // namespace mcvio
