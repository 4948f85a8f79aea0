#pragma once
// IMU measurements from a trajectory. Continuous-time densities as in EuRoC/Kalibr
// sensor.yaml are discretised at the sample period dt:
//   white noise    n_d ~ N(0, (sigma_c / sqrt(dt))^2)  per sample
//   bias walk      b_{k+1} = b_k + N(0, (sigma_rw * sqrt(dt))^2)
// gyro  = omega_body + b_g + n_g
// accel = R_world_body^T (a_world - g_world) + b_a + n_a,   g_world = (0, 0, -|g|)
#include <cstdint>
#include <vector>

#include "mcvio/core/sensor.hpp"
#include "mcvio/io/config.hpp"
#include "mcvio/sim/spline.hpp"

namespace mcvio::sim {

struct ImuSynthOptions {
  double rate_hz = 200.0;
  bool noise = true;
  Vec3 initial_gyro_bias = Vec3::Zero();
  Vec3 initial_accel_bias = Vec3::Zero();
  std::uint64_t seed = 1;
};

struct ImuSynthResult {
  std::vector<ImuSample> samples;
  std::vector<GroundTruthState> truth;  ///< one state per sample, biases included
};

/// Samples at t_start + k / rate for t <= t_end.
ImuSynthResult synthesizeImu(const PoseSpline& trajectory, Timestamp t_start, Timestamp t_end, const ImuConfig& imu,
                             const ImuSynthOptions& options);

}  // namespace mcvio::sim
