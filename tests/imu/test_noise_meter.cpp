// The IMU noise meter: white-noise densities from second differences of the samples, robust
// to glitches, blind to smooth motion; the estimator's noise model raised from it.
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

#include "imu/euroc_imu.hpp"
#include "mcvio/imu/noise_meter.hpp"

using namespace mcvio;

namespace {

// 200 Hz samples for `seconds`: white noise of the given densities (variance density^2 *
// rate per sample) on a smooth motion — 3 m/s^2 at 1 Hz and 1 rad/s at 0.5 Hz, more than a
// drone or a walker turns and accelerates.
std::vector<ImuSample> samples(double accel_density, double gyro_density, double seconds, std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> n(0, 1);
  const double rate = 200.0;
  std::vector<ImuSample> out;
  for (int k = 0; k < static_cast<int>(seconds * rate); ++k) {
    const double t = k / rate;
    ImuSample s;
    s.t = fromSeconds(100.0 + t);
    s.accel = Vec3(3 * std::sin(2 * M_PI * t), 0.5 * std::cos(2 * M_PI * t), 9.81);
    s.gyro = Vec3(std::sin(M_PI * t), 0.2, -0.3 * std::cos(M_PI * t));
    for (int a = 0; a < 3; ++a) {
      s.accel[a] += accel_density * std::sqrt(rate) * n(rng);
      s.gyro[a] += gyro_density * std::sqrt(rate) * n(rng);
    }
    out.push_back(s);
  }
  return out;
}

}  // namespace

TEST(ImuNoiseMeter, RecoversTheDensitiesUnderASmoothMotion) {
  // Each 0.5 s block's median of 300 squared differences estimates the density to ~7 % (the
  // sample median's variance, 1 / (4 n f(m)^2) for the chi-square density f at its median),
  // and the 2 s average pools about eight blocks: ~3 %. The motion's second differences, A
  // omega^2 dt^2 = 3e-3 m/s^2, are a twentieth of the smaller noise's (sqrt(6) * 0.028).
  // Tolerance 10 %: over three standard deviations.
  for (const auto& [a, g] : {std::pair{2.0e-3, 1.7e-4}, std::pair{0.08, 0.003}}) {
    for (std::uint32_t seed : {1u, 2u, 3u}) {
      ImuNoiseMeter m;
      for (const auto& s : samples(a, g, 10.0, seed)) m.add(s);
      ASSERT_TRUE(m.accelDensity() && m.gyroDensity());
      EXPECT_NEAR(*m.accelDensity() / a, 1.0, 0.10) << a << " seed " << seed;
      EXPECT_NEAR(*m.gyroDensity() / g, 1.0, 0.10) << g << " seed " << seed;
    }
  }
}

TEST(ImuNoiseMeter, IsEmptyUntilOneTimeConstantAndSkipsGapsAndGlitches) {
  auto s = samples(0.08, 0.003, 10.0, 7);
  ImuNoiseMeter early;
  for (std::size_t k = 0; k < 300; ++k) early.add(s[k]);  // 1.5 s
  EXPECT_FALSE(early.accelDensity());
  ImuNoiseMeter clean, dirty;
  for (const auto& x : s) clean.add(x);
  // A 250 m/s^2 glitch in one sample, a NaN in another, and a 0.3 s gap: the glitch is one of
  // 300 values in its block's median, the NaN and the triples across the gap are skipped.
  s[1000].accel.x() += 250.0;
  s[1400].gyro.y() = std::nan("");
  s.erase(s.begin() + 1500, s.begin() + 1560);
  for (const auto& x : s) dirty.add(x);
  ASSERT_TRUE(dirty.accelDensity() && dirty.gyroDensity());
  EXPECT_NEAR(*dirty.accelDensity() / *clean.accelDensity(), 1.0, 0.05);
  EXPECT_NEAR(*dirty.gyroDensity() / *clean.gyroDensity(), 1.0, 0.05);
}

TEST(ImuNoiseMeter, RaisesTheConfiguredDensitiesOnlyWhereTheDataShowFarMore) {
  const ImuConfig c = test::eurocImu();
  ImuNoiseMeter none;
  EXPECT_EQ(noiseFromData(c, none).accel_noise_density, c.accel_noise_density);  // nothing measured yet
  // Noise as configured: kept to the bit.
  ImuNoiseMeter same;
  for (const auto& s : samples(c.accel_noise_density, c.gyro_noise_density, 6.0, 4)) same.add(s);
  const ImuConfig kept = noiseFromData(c, same);
  EXPECT_EQ(kept.accel_noise_density, c.accel_noise_density);
  EXPECT_EQ(kept.gyro_noise_density, c.gyro_noise_density);
  // A vibrating rig (40 and 20 times the datasheet): raised to the measurement; the random
  // walks, which second differences do not see, as configured.
  ImuNoiseMeter shaking;
  for (const auto& s : samples(0.08, 0.0034, 6.0, 5)) shaking.add(s);
  const ImuConfig raised = noiseFromData(c, shaking);
  EXPECT_EQ(raised.accel_noise_density, *shaking.accelDensity());
  EXPECT_EQ(raised.gyro_noise_density, *shaking.gyroDensity());
  EXPECT_NEAR(raised.accel_noise_density, 0.08, 0.008);
  EXPECT_EQ(raised.accel_random_walk, c.accel_random_walk);
  EXPECT_EQ(raised.gyro_random_walk, c.gyro_random_walk);
}
