#pragma once
// A rig's pose from known 3D points seen as bearings by any of its cameras, in four degrees
// of freedom: position and a turn about the vertical. Roll and pitch are the odometry's —
// gravity makes them observable and they do not drift — so three points make a hypothesis
// by linear least squares (no polynomial solver), and the bearings may point anywhere,
// behind a fisheye's image plane included (the error is an angle, not a pixel).
#include <cstdint>
#include <optional>
#include <vector>

#include "mcvio/core/geometry.hpp"

namespace mcvio {

struct PointBearing {
  Vec3 p_world = Vec3::Zero();
  Vec3 bearing = Vec3::UnitZ();  ///< unit, in camera `slot`'s frame
  int slot = 0;
};

struct AbsolutePoseOptions {
  double inlier_angle_rad = 0.005;  ///< a bearing within this angle of its point is an inlier
  int iterations = 300;             ///< RANSAC hypotheses
  int min_inliers = 20;
  std::uint64_t seed = 1;  ///< the samples' generator (fixed: the same answer every run)
};

struct AbsolutePose {
  Pose T_world_body;
  std::vector<bool> inlier;  ///< per correspondence
  int inliers = 0;
  /// The information (inverse covariance) of [psi, p_world] from the inliers' Gauss-Newton
  /// normal matrix at their own residuals' RMS (at least a quarter of the inlier angle): a
  /// narrow view confuses a turn with a sideways shift, and this says by how much.
  Eigen::Matrix4d information = Eigen::Matrix4d::Zero();
  double rms_angle_rad = 0;
};

/// RANSAC over three-point hypotheses, then Gauss-Newton on the inliers. `attitude` gives the
/// roll and pitch (its turn about world z is free: the result's rotation is Rz(psi) *
/// attitude). nullopt with fewer than min_inliers.
std::optional<AbsolutePose> solveAbsolutePose4Dof(const std::vector<PointBearing>& correspondences,
                                                  const std::vector<Pose>& T_body_cam, const Quat& attitude,
                                                  const AbsolutePoseOptions& options);

/// The angle between a bearing and the direction to its point from a body pose.
double bearingErrorRad(const PointBearing& c, const Pose& T_world_body, const Pose& T_body_cam);

}  // namespace mcvio
