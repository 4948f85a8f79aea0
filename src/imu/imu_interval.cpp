#include "mcvio/imu/imu_interval.hpp"

#include <algorithm>
#include <cmath>

namespace mcvio {

ImuSample interpolateImu(const ImuSample& a, const ImuSample& b, Timestamp t) {
  if (b.t == a.t) return {t, b.gyro, b.accel};
  const double s = static_cast<double>(t - a.t) / static_cast<double>(b.t - a.t);
  return {t, a.gyro + s * (b.gyro - a.gyro), a.accel + s * (b.accel - a.accel)};
}

std::vector<ImuSample> imuInterval(const std::deque<ImuSample>& imu, Timestamp t0, Timestamp t1, double* max_gap_s) {
  std::vector<ImuSample> out;
  double gap = 0;
  if (imu.empty()) {
    if (max_gap_s) *max_gap_s = toSeconds(t1 - t0);
    return out;
  }
  std::size_t i = 0;
  while (i + 1 < imu.size() && imu[i + 1].t <= t0) ++i;
  out.push_back(imu[i].t <= t0 && i + 1 < imu.size() ? interpolateImu(imu[i], imu[i + 1], t0)
                                                      : ImuSample{t0, imu[i].gyro, imu[i].accel});
  for (std::size_t k = i; k < imu.size(); ++k) {
    if (imu[k].t <= t0) continue;
    if (imu[k].t >= t1) {
      out.push_back(k > 0 ? interpolateImu(imu[k - 1], imu[k], t1) : ImuSample{t1, imu[k].gyro, imu[k].accel});
      break;
    }
    out.push_back(imu[k]);
  }
  if (out.back().t < t1) out.push_back({t1, out.back().gyro, out.back().accel});
  // Gaps between the raw samples that span the interval (an interpolated end point would
  // hide them), and the stretches before the first or after the last sample. Past the last
  // sample the gap runs from that sample, not from t0: an interval wholly after the buffer's
  // end is that much extrapolation, however short the interval itself.
  for (std::size_t k = 1; k < imu.size(); ++k)
    if (imu[k].t > t0 && imu[k - 1].t < t1) gap = std::max(gap, toSeconds(imu[k].t - imu[k - 1].t));
  if (imu.back().t < t1) gap = std::max(gap, toSeconds(t1 - imu.back().t));
  if (imu.front().t > t0) gap = std::max(gap, toSeconds(std::min(imu.front().t, t1) - t0));
  if (max_gap_s) *max_gap_s = gap;
  return out;
}

std::vector<bool> uncoveredSteps(const std::deque<ImuSample>& imu, const std::vector<ImuSample>& interval,
                                 double tolerated_gap_s) {
  std::vector<bool> out(interval.size() > 1 ? interval.size() - 1 : 0, imu.empty());
  if (imu.empty()) return out;
  const auto later = [](const ImuSample& s, Timestamp t) { return s.t < t; };
  for (std::size_t k = 0; k + 1 < interval.size(); ++k) {
    const Timestamp a = interval[k].t, b = interval[k + 1].t;
    // The raw samples either side of the step: the last at or before a, the first at or after b.
    const auto hi = std::lower_bound(imu.begin(), imu.end(), b, later);
    auto lo = std::upper_bound(imu.begin(), imu.end(), a, [](Timestamp t, const ImuSample& s) { return t < s.t; });
    const bool has_lo = lo != imu.begin();
    if (has_lo) --lo;
    double span;
    if (has_lo && hi != imu.end())
      span = toSeconds(hi->t - lo->t);
    else if (has_lo)
      span = toSeconds(b - lo->t);  // past the last sample: held since it
    else if (hi != imu.end())
      span = toSeconds(hi->t - a);  // before the first sample
    else
      span = toSeconds(b - a);
    out[k] = span > tolerated_gap_s;
  }
  return out;
}

ImuStats imuStats(const std::vector<ImuSample>& samples) {
  ImuStats st;
  st.count = samples.size();
  if (samples.empty()) return st;
  const double n = static_cast<double>(samples.size());
  for (const auto& x : samples) st.gyro_mean += x.gyro, st.accel_mean += x.accel;
  st.gyro_mean /= n;
  st.accel_mean /= n;
  double vg = 0, va = 0;
  for (const auto& x : samples) vg += (x.gyro - st.gyro_mean).squaredNorm(), va += (x.accel - st.accel_mean).squaredNorm();
  st.gyro_std = std::sqrt(vg / n);
  st.accel_std = std::sqrt(va / n);
  return st;
}

}  // namespace mcvio
