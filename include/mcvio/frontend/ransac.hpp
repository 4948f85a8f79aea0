#pragma once
// Outlier rejection between two views on unit bearings (not normalised image planes), so it
// works for fisheye fields of view beyond 90 degrees. With a rotation prior (the gyro) the
// model is the translation direction alone, from two correspondences; without one, the
// essential matrix from eight (linear, rank-2 enforced). The residual is the angle between a
// bearing and its epipolar plane.
#include <cstdint>
#include <optional>
#include <vector>

#include "mcvio/core/geometry.hpp"

namespace mcvio {

struct RansacOptions {
  double threshold_rad = 1.0 / 460.0;  ///< residual angle for an inlier (1 px at f = 460)
  double confidence = 0.99;
  int max_iterations = 200;
  std::uint64_t seed = 1;
};

/// Inlier flags for correspondences prev[i] <-> curr[i]. `R_prev_curr` rotates current-frame
/// vectors into the previous frame. With fewer than the minimal sample, all are inliers.
std::vector<bool> ransacBearings(const std::vector<Vec3>& prev, const std::vector<Vec3>& curr,
                                 const std::optional<Mat3>& R_prev_curr, const RansacOptions& options);

/// Angle of `curr` from the epipolar plane of `prev` for relative pose (R_curr_prev, t).
double epipolarAngle(const Vec3& prev, const Vec3& curr, const Mat3& R_curr_prev, const Vec3& t);

}  // namespace mcvio
