#pragma once
// A C2 pose trajectory: a uniform cubic B-spline on R^3 for position and a cumulative cubic
// B-spline on SO(3) for orientation (Kim et al. 1995; derivatives after Sommer et al. 2020).
// Position, velocity, acceleration and angular velocity are analytic and mutually consistent,
// which is what makes a synthesized IMU integrate back to the same trajectory.
#include <vector>

#include "mcvio/core/geometry.hpp"
#include "mcvio/core/time.hpp"

namespace mcvio::sim {

struct SplineState {
  Pose T_world_body;
  Vec3 v_world = Vec3::Zero();      ///< d p / dt
  Vec3 a_world = Vec3::Zero();      ///< d^2 p / dt^2
  Vec3 omega_body = Vec3::Zero();   ///< R^T dR/dt = [omega]x
};

class PoseSpline {
 public:
  PoseSpline() = default;
  /// Control pose k sits at time t0 + k * dt. At least 4 control poses.
  PoseSpline(Timestamp t0, Duration dt, std::vector<Pose> control);

  /// Least-squares fit of the position controls to stamped poses (with a small smoothness
  /// term, so sparse or noisy ground truth gives a well-behaved curve); orientation controls
  /// are the samples' rotations slerped at the knot times. Samples must span > 3 knots.
  static PoseSpline fit(const std::vector<std::pair<Timestamp, Pose>>& samples, Duration knot_dt);

  /// The time range where the spline is defined: [t0 + dt, t0 + (N-2) dt).
  Timestamp startTime() const { return t0_ + dt_; }
  Timestamp endTime() const { return t0_ + static_cast<Timestamp>(control_.size() - 2) * dt_ - 1; }
  bool contains(Timestamp t) const { return t >= startTime() && t <= endTime(); }

  /// State at t (clamped to the defined range).
  SplineState evaluate(Timestamp t) const;
  Pose pose(Timestamp t) const { return evaluate(t).T_world_body; }

  const std::vector<Pose>& control() const { return control_; }
  Duration knotSpacing() const { return dt_; }

 private:
  Timestamp t0_ = 0;
  Duration dt_ = 1;
  std::vector<Pose> control_;
};

}  // namespace mcvio::sim
