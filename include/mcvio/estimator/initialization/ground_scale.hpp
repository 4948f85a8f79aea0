#pragma once
// Metric scale from the ground: a ground robot's cameras stand a known height above a flat
// floor (a mounting constant, like the extrinsics). In the principal camera's SfM, known
// only up to a scale λ, the floor's points lie on a plane at some distance d from the
// camera; λ = camera height / d. This needs neither acceleration nor rotation, so it fixes
// the scale where the IMU and the rig's lever arms cannot: a robot driving straight at
// constant speed. The floor is found as the farthest-below dense layer of the points below
// the camera (nothing lies under the floor; box tops and walls lie above it), refined by a
// plane fit whose normal must agree with gravity, and refused when many points lie beneath
// it (then it was not the floor).
#include <optional>
#include <vector>

#include "mcvio/core/geometry.hpp"

namespace mcvio {

struct GroundScaleOptions {
  double camera_height_m = 0;       ///< the camera's height above the floor, metres (> 0)
  double min_depression_deg = 8;    ///< points at least this far below the horizon (near it, a tilt φ of
                                    ///< the down direction changes a depth below the camera by φ / tan θ)
  double layer_width = 0.04;        ///< the first layer: heights within ±this (relative) of its centre
  double plane_tolerance = 0.03;    ///< plane inliers: distance within this fraction of the camera's
  int min_points = 12;              ///< inliers needed
  double max_below_fraction = 0.2;  ///< of the points below the camera, at most this share beneath the plane
  double max_tilt_deg = 5;          ///< the plane's normal within this of the down direction
  double model_rel_sigma = 0.01;    ///< relative error floor: flatness, mounting height, extrinsics
};

struct GroundScale {
  double scale = 0;      ///< metres per SfM unit
  double sigma = 0;      ///< its standard deviation
  int points = 0;        ///< plane inliers
  int below = 0;         ///< candidate points beneath the plane
  double tilt_deg = 0;   ///< angle between the plane's normal and the down direction
};

/// `points`: triangulated points in the SfM frame; `camera`: the camera's centre there, at
/// the frame whose height `options.camera_height_m` gives; `down`: the gravity's direction
/// in the SfM frame. nullopt when no floor is found (too few points below the camera, no
/// plane, a plane tilted against gravity or with many points beneath it).
std::optional<GroundScale> groundScale(const std::vector<Vec3>& points, const Vec3& camera, const Vec3& down,
                                       const GroundScaleOptions& options);

}  // namespace mcvio
