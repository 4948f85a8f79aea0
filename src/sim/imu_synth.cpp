#include "mcvio/sim/imu_synth.hpp"

#include <cmath>
#include <random>

namespace mcvio::sim {

ImuSynthResult synthesizeImu(const PoseSpline& traj, Timestamp t_start, Timestamp t_end, const ImuConfig& imu,
                             const ImuSynthOptions& o) {
  ImuSynthResult out;
  std::mt19937_64 rng(o.seed);
  std::normal_distribution<double> n01(0.0, 1.0);
  auto gauss = [&] { return Vec3(n01(rng), n01(rng), n01(rng)); };
  const double dt = 1.0 / o.rate_hz;
  const Vec3 g_world(0, 0, -imu.gravity_magnitude);
  Vec3 bg = o.initial_gyro_bias, ba = o.initial_accel_bias;
  for (std::int64_t k = 0;; ++k) {
    const Timestamp t = t_start + static_cast<Timestamp>(std::llround(static_cast<double>(k) * 1e9 / o.rate_hz));
    if (t > t_end) break;
    const SplineState s = traj.evaluate(t);
    ImuSample m;
    m.t = t;
    m.gyro = s.omega_body + bg;
    m.accel = s.T_world_body.q().conjugate() * (s.a_world - g_world) + ba;
    if (o.noise) {
      m.gyro += imu.gyro_noise_density / std::sqrt(dt) * gauss();
      m.accel += imu.accel_noise_density / std::sqrt(dt) * gauss();
    }
    out.samples.push_back(m);
    out.truth.push_back({t, s.T_world_body, s.v_world, bg, ba});
    if (o.noise) {
      bg += imu.gyro_random_walk * std::sqrt(dt) * gauss();
      ba += imu.accel_random_walk * std::sqrt(dt) * gauss();
    }
  }
  return out;
}

}  // namespace mcvio::sim
