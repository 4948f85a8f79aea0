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
  if (count_ < kHistory) {
    prev_[count_++] = s;
    return;
  }
  // The six samples (five kept, this one) must be evenly spaced: a gap's or a jitter's
  // differences are not the noise's. The first step sets the spacing the other four match.
  const double dt = toSeconds(prev_[1].t - prev_[0].t);
  bool even = dt > 0 && dt <= 0.1;
  for (int i = 2; i <= kHistory && even; ++i) {
    const double step = toSeconds((i < kHistory ? prev_[i].t : s.t) - prev_[i - 1].t);
    even = step > 0 && std::abs(step - dt) <= 0.1 * dt;
  }
  if (even) {
    // Means of pairs p0 = (x0 + x1) / 2, p1 = (x2 + x3) / 2, p2 = (x4 + x5) / 2, and their
    // second difference: white noise of variance s^2 per sample gives it variance 3 s^2, and
    // s^2 = density^2 / dt, so per axis d^2 / 3 * dt estimates density^2.
    const Vec3 da =
        0.5 * ((s.accel + prev_[4].accel) - 2 * (prev_[3].accel + prev_[2].accel) + (prev_[1].accel + prev_[0].accel));
    const Vec3 dg =
        0.5 * ((s.gyro + prev_[4].gyro) - 2 * (prev_[3].gyro + prev_[2].gyro) + (prev_[1].gyro + prev_[0].gyro));
    if (da.allFinite() && dg.allFinite()) {
      for (int k = 0; k < 3; ++k) {
        accel_q_.push_back(da[k] * da[k] / 3.0 * dt);
        gyro_q_.push_back(dg[k] * dg[k] / 3.0 * dt);
      }
      block_s_ += dt;
      if (block_s_ >= kBlockS || accel_q_.size() >= 3 * 512) closeBlock();
    }
  }
  for (int i = 0; i + 1 < kHistory; ++i) prev_[i] = prev_[i + 1];
  prev_[kHistory - 1] = s;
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
