#pragma once
// Metric scale from the rig itself: the principal camera's SfM trajectory is known up to a
// scale λ, but the other cameras sit at known (metric) lever arms from it. Camera s at frame
// k is at λ c_k + R_k (p_bs - p_bp): where the body rotates, the lever-arm term moves the
// subordinate camera by a metric amount that λ c_k cannot imitate, so its feature tracks fix
// λ. Every observation is linear in (point, λ) — the point lies on the observed ray — and
// each point is eliminated by its own 3x3 block, leaving a 1-D least-squares problem in λ.
// Without rotation the lever arm is a constant offset and λ is unobservable: the returned
// standard deviation says so. This is independent of the accelerometer, so it rescues the
// cases where the IMU hardly sees the scale (a ground robot at constant speed) and checks it
// where it does.
#include <cstdint>
#include <optional>
#include <unordered_map>
#include <vector>

#include "mcvio/core/geometry.hpp"

namespace mcvio {

struct RigScaleCamera {
  Pose T_body_cam;
  std::vector<std::unordered_map<std::uint64_t, Vec3>> bearings;  ///< per window frame: feature id -> unit bearing
  double sigma_rad = 1e-3;  ///< the nominal bearing noise (pixel noise / focal length)
};

struct RigScale {
  double scale = 0;      ///< metres per SfM unit
  double sigma = 0;      ///< its standard deviation (residual-based, at least the nominal noise)
  int features = 0;      ///< points used after outlier removal
  int observations = 0;
};

/// c[k]: the principal camera's positions in the SfM frame (up to scale); R_body[k]: body
/// rotations in that frame; p_bc: the principal camera's position in the body. `guess`
/// (> 0) only sets the ranges used to weight observations in the first pass. nullopt when
/// fewer than 8 usable points remain.
std::optional<RigScale> rigScale(const std::vector<Vec3>& c, const std::vector<Mat3>& R_body, const Vec3& p_bc,
                                 const std::vector<RigScaleCamera>& cameras, double guess);

}  // namespace mcvio
