#pragma once
// Relative pose of two calibrated views from bearings: the five-point essential-matrix
// solver (Stewenius, Engels, Nister 2006: the null space of the epipolar constraints, the
// ten cubic constraints det(E) = 0 and 2 E E^T E - tr(E E^T) E = 0, Gauss-Jordan on the
// 10x20 coefficient matrix and the eigenvectors of the 10x10 action matrix), its RANSAC on
// bearings with a tangent-plane Sampson error (any field of view), and the decomposition
// into R, t by cheirality. Convention: x2 = R x1 + t, so b2^T E b1 = 0 with E = [t]x R.
#include <cstdint>
#include <optional>
#include <vector>

#include "mcvio/core/geometry.hpp"

namespace mcvio {

/// All real essential matrices (up to 10) consistent with five bearing pairs.
std::vector<Mat3> fivePointEssential(const Vec3* b1, const Vec3* b2);

/// First-order (Sampson) angular error of a correspondence under E, for unit bearings [rad^2].
double sampsonError(const Mat3& E, const Vec3& b1, const Vec3& b2);

/// R, t (|t| = 1) of E whose triangulated points lie in front of both bearings for most of
/// the given pairs; nullopt when no decomposition has a majority in front.
struct RelativePose {
  Mat3 R = Mat3::Identity();
  Vec3 t = Vec3::Zero();
  int in_front = 0;
};
std::optional<RelativePose> decomposeEssential(const Mat3& E, const std::vector<Vec3>& b1, const std::vector<Vec3>& b2,
                                               const std::vector<char>& use);

struct FivePointRansacOptions {
  double threshold_rad = 1.0 / 460.0;  ///< angular inlier threshold (1 px at f = 460)
  int max_iterations = 200;
  double confidence = 0.999;
  std::uint64_t seed = 1;
};

struct FivePointResult {
  RelativePose pose;
  Mat3 E = Mat3::Zero();
  std::vector<char> inliers;
  int inlier_count = 0;
};

/// RANSAC over minimal five-point samples; nullopt with fewer than 8 pairs or no pose.
std::optional<FivePointResult> fivePointRansac(const std::vector<Vec3>& b1, const std::vector<Vec3>& b2,
                                               const FivePointRansacOptions& options);

}  // namespace mcvio
