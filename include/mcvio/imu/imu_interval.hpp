#pragma once
// The IMU samples of a time interval, as the preintegration wants them: end points
// interpolated at exactly t0 and t1 (held constant past the buffer's ends), and the longest
// gap between the raw samples that span it, so callers can tell a covered interval from a
// gap that interpolation would hide.
#include <deque>
#include <vector>

#include "mcvio/core/sensor.hpp"

namespace mcvio {

/// Linear interpolation of two samples at time t (b's values if they share a time).
ImuSample interpolateImu(const ImuSample& a, const ImuSample& b, Timestamp t);

/// Samples covering [t0, t1] (empty only when `imu` is); *max_gap_s (if given) receives the
/// longest gap between raw samples in the interval, counting a buffer ending before t1 or
/// starting after t0 as a gap up to it.
std::vector<ImuSample> imuInterval(const std::deque<ImuSample>& imu, Timestamp t0, Timestamp t1, double* max_gap_s = nullptr);

/// Per step of `interval` (imuInterval's output; step k runs from sample k to k + 1): whether
/// it lies in a stretch the raw samples do not cover, that is between two raw samples more
/// than `tolerated_gap_s` apart, or more than that past the last raw sample or before the
/// first. Such a step's motion is a guess (interpolated or held), which the preintegration
/// must not weigh as a measurement.
std::vector<bool> uncoveredSteps(const std::deque<ImuSample>& imu, const std::vector<ImuSample>& interval,
                                 double tolerated_gap_s);

/// Mean and standard deviation (RMS about the mean, per sample) of gyro and accelerometer
/// over some samples: how the initializer's static start and the estimator's zero-velocity
/// test tell a rig at rest.
struct ImuStats {
  Vec3 gyro_mean = Vec3::Zero(), accel_mean = Vec3::Zero();
  double gyro_std = 0, accel_std = 0;
  std::size_t count = 0;
};
ImuStats imuStats(const std::vector<ImuSample>& samples);

}  // namespace mcvio
