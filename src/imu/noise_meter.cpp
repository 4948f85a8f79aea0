#include "mcvio/imu/noise_meter.hpp"

#include <algorithm>
#include <cmath>

namespace mcvio {

namespace {
constexpr double kBlockS = 0.5;
// Each value is clipped at this many times its block's median before the block's mean: a
// Gaussian's squares pass it with probability 0.9993 (|z| < 3.4), a vibration's heavy tail
// mostly does, a glitch is cut down to it.
constexpr double kClip = 25.0;

// The mean of v with each value clipped at kClip times v's median (v is reordered).
double clippedMean(std::vector<double>& v) {
  auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
  std::nth_element(v.begin(), mid, v.end());
  const double cap = kClip * *mid;
  double sum = 0;
  for (const double x : v) sum += std::min(x, cap);
  return sum / static_cast<double>(v.size());
}
}  // namespace

ImuNoiseMeter::ImuNoiseMeter(double time_constant_s) : tau_(time_constant_s) {
  accel_q_.reserve(3 * 512);
  gyro_q_.reserve(3 * 512);
}

void ImuNoiseMeter::add(const ImuSample& s) {
  if (count_ < 2) {
    prev_[count_++] = s;
    return;
  }
  const ImuSample& a = prev_[0];
  const ImuSample& b = prev_[1];
  const double dt1 = toSeconds(b.t - a.t), dt2 = toSeconds(s.t - b.t);
  if (dt1 > 0 && dt2 > 0 && dt1 <= 0.1 && dt2 <= 0.1 && std::abs(dt1 - dt2) <= 0.1 * dt1) {
    const double dt = 0.5 * (dt1 + dt2);
    // Per axis d^2 / 6 estimates the sample variance s^2 = density^2 / dt.
    const Vec3 da = s.accel - 2 * b.accel + a.accel, dg = s.gyro - 2 * b.gyro + a.gyro;
    if (da.allFinite() && dg.allFinite()) {
      for (int k = 0; k < 3; ++k) {
        accel_q_.push_back(da[k] * da[k] / 6.0 * dt);
        gyro_q_.push_back(dg[k] * dg[k] / 6.0 * dt);
      }
      block_s_ += dt;
      if (block_s_ >= kBlockS || accel_q_.size() >= 3 * 512) closeBlock();
    }
  }
  prev_[0] = prev_[1];
  prev_[1] = s;
}

void ImuNoiseMeter::closeBlock() {
  const double keep = std::exp(-block_s_ / tau_);
  accel_sum_ = keep * accel_sum_ + (1 - keep) * clippedMean(accel_q_);
  gyro_sum_ = keep * gyro_sum_ + (1 - keep) * clippedMean(gyro_q_);
  weight_ = keep * weight_ + (1 - keep);
  span_s_ += block_s_;
  block_s_ = 0;
  accel_q_.clear();
  gyro_q_.clear();
}

std::optional<double> ImuNoiseMeter::accelDensity() const {
  if (span_s_ < tau_ || weight_ <= 0) return std::nullopt;
  return std::sqrt(accel_sum_ / weight_);
}

std::optional<double> ImuNoiseMeter::gyroDensity() const {
  if (span_s_ < tau_ || weight_ <= 0) return std::nullopt;
  return std::sqrt(gyro_sum_ / weight_);
}

ImuConfig noiseFromData(const ImuConfig& configured, const ImuNoiseMeter& meter, double raise_at) {
  ImuConfig out = configured;
  if (const auto a = meter.accelDensity(); a && *a >= raise_at * configured.accel_noise_density)
    out.accel_noise_density = *a;
  if (const auto g = meter.gyroDensity(); g && *g >= raise_at * configured.gyro_noise_density)
    out.gyro_noise_density = *g;
  return out;
}

}  // namespace mcvio
