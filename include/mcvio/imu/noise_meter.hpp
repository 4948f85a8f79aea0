#pragma once
// The IMU's white-noise densities as its samples show them. A datasheet's densities are the
// sensor's on a bench; on a drone the rotors shake it far more (EuRoC V1_01 in flight, by
// this meter: 0.033 m/s^2/sqrt(Hz) against the datasheet's 0.002, the gyroscope 0.0013
// against 0.00017), and a preintegration that trusts the datasheet is overconfident by as
// much. The meter estimates the densities from second differences of the means of sample
// pairs, (x5 + x4) / 2 - (x3 + x2) + (x1 + x0) / 2: white noise of variance s^2 per sample
// gives them variance 3 s^2, while a smooth motion's share is its rate of change of slope
// over (2 dt)^2, which motion at a drone's or a walker's pace keeps small at an IMU's rate.
// The pairs' means are there for the rotors: their vibration lies near the Nyquist
// frequency, where it hardly moves a preintegration (a sum of samples: it cancels) but
// dominates differences of single samples (the meter's first form). On V1_01 in flight those
// read 0.08 m/s^2/sqrt(Hz), the pairs' means 0.033 and means of four 0.039: the noise is
// not white, and the estimator did better with the pairs' figure than with either
// (docs/benchmarks.md, session 38).
// Each 0.5 s block gives the mean of its squared differences, each clipped at 25 times the
// block's median (a variance is a mean of squares, and a vibration's tail belongs to it; a
// glitch of 250 m/s^2 in one sample is cut down), the blocks an exponential average.
#include <optional>
#include <vector>

#include "mcvio/core/sensor.hpp"
#include "mcvio/io/config.hpp"

namespace mcvio {

class ImuNoiseMeter {
 public:
  /// `time_constant_s`: the estimate is an exponential average over about this much time.
  explicit ImuNoiseMeter(double time_constant_s = 2.0);

  /// Samples in time order. A triple with unequal spacing (beyond 10 %) or a step longer
  /// than 0.1 s is skipped: its second difference is not the noise's.
  void add(const ImuSample& s);

  /// Densities [m/s^2/sqrt(Hz)], [rad/s/sqrt(Hz)], the mean over the three axes; empty until
  /// samples spanning one time constant have been seen.
  std::optional<double> accelDensity() const;
  std::optional<double> gyroDensity() const;

 private:
  void closeBlock();

  static constexpr int kHistory = 5;  // the samples before the newest that a difference spans
  double tau_;
  int count_ = 0;  // samples in the history below
  ImuSample prev_[kHistory];
  std::vector<double> accel_q_, gyro_q_;              // the open block's per-axis density^2 samples
  double block_s_ = 0;                                // time the open block covers
  double span_s_ = 0;                                 // time the closed blocks cover
  double accel_sum_ = 0, gyro_sum_ = 0, weight_ = 0;  // over blocks, exponentially weighted
};

/// The noise model the estimator uses: the configured densities, each raised to the meter's
/// where that is `raise_at` times the configured one or more. A 2 s estimate of noise that
/// matches the model spreads by about +-5 % (the synthesized IMUs), so a right datasheet
/// value stays as it is, bit for bit; the random walks stay as configured.
ImuConfig noiseFromData(const ImuConfig& configured, const ImuNoiseMeter& meter, double raise_at = 1.5);

}  // namespace mcvio
