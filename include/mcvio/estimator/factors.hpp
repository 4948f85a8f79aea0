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

/// Visual factor between the host frame (where the feature's inverse depth lives) and a
/// target frame of the same camera: the predicted bearing's difference from the observed
/// one, on the tangent plane of the observed bearing (so any field of view works),
/// scaled by `sqrt_weight` = focal / pixel sigma * sqrt(camera weight alpha).
class BearingFactor {
 public:
  BearingFactor(const Vec3& bearing_host, const Vec3& bearing_target, double sqrt_weight);
  static ceres::CostFunction* create(const Vec3& bearing_host, const Vec3& bearing_target, double sqrt_weight);

  template <typename T>
  bool operator()(const T* pose_host, const T* pose_target, const T* extrinsic, const T* inv_depth, T* residual) const;

  /// Two unit vectors spanning the tangent plane of `b`.
  static Eigen::Matrix<double, 3, 2> tangentBasis(const Vec3& b);

 private:
  Vec3 host_, target_;
  Eigen::Matrix<double, 3, 2> basis_;
  double weight_;
};

}  // namespace mcvio
