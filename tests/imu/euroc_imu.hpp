#pragma once
// The EuRoC IMU's datasheet noise (its sensor.yaml), for the IMU tests.
#include "mcvio/io/config.hpp"

namespace mcvio::test {

inline ImuConfig eurocImu() {
  ImuConfig c;
  c.gyro_noise_density = 1.6968e-04;
  c.gyro_random_walk = 1.9393e-05;
  c.accel_noise_density = 2.0e-3;
  c.accel_random_walk = 3.0e-3;
  return c;
}

}  // namespace mcvio::test
