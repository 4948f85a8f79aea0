#include "mcvio/frontend/track_quality.hpp"

#include <algorithm>
#include <cmath>
#include <unordered_map>

namespace mcvio {

Summary summarize(std::vector<double> v) {
  Summary s;
  s.count = v.size();
  if (v.empty()) return s;
  double sum = 0;
  for (double x : v) sum += x;
  s.mean = sum / static_cast<double>(v.size());
  auto quantile = [&](double q) {
    const std::size_t k = std::min(v.size() - 1, static_cast<std::size_t>(std::floor(q * static_cast<double>(v.size() - 1) + 0.5)));
    std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(k), v.end());
    return v[k];
  };
  s.median = quantile(0.5);
  s.p95 = quantile(0.95);
  return s;
}

std::optional<double> RangeImage::at(const Vec2& px) const {
  const int x = static_cast<int>(std::floor(px.x())), y = static_cast<int>(std::floor(px.y()));
  if (x < 1 || y < 1 || x + 2 >= width || y + 2 >= height) return std::nullopt;
  std::uint16_t lo = 65535, hi = 0;
  for (int dy = -1; dy <= 2; ++dy)
    for (int dx = -1; dx <= 2; ++dx) {
      const std::uint16_t v = mm[static_cast<std::size_t>(y + dy) * width + x + dx];
      lo = std::min(lo, v);
      hi = std::max(hi, v);
    }
  if (lo == 0 || hi > 1.05 * lo) return std::nullopt;
  const double fx = px.x() - x, fy = px.y() - y;
  auto r = [&](int xx, int yy) { return static_cast<double>(mm[static_cast<std::size_t>(yy) * width + xx]); };
  const double v = (1 - fx) * (1 - fy) * r(x, y) + fx * (1 - fy) * r(x + 1, y) + (1 - fx) * fy * r(x, y + 1) + fx * fy * r(x + 1, y + 1);
  return v * 1e-3;
}

std::vector<double> TrackQuality::cellOccupancy() const {
  std::vector<double> share(cell_frames_.size(), 0.0);
  if (occupancy_.empty()) return share;
  for (std::size_t k = 0; k < share.size(); ++k) share[k] = cell_frames_[k] / static_cast<double>(occupancy_.size());
  return share;
}

void TrackQuality::addFrame(const CameraFeatures& cf, int width, int height) {
  features_.push_back(static_cast<double>(cf.features.size()));
  new_features_.push_back(cf.new_features);
  // Cells holding any feature, and cells holding a tracked one (seen in an earlier frame too:
  // a corner detected and lost at once gives the estimator nothing).
  bool cell[kGrid][kGrid] = {}, tracked[kGrid][kGrid] = {};
  std::map<std::uint64_t, int> now;
  for (const auto& f : cf.features) {
    const int cx = std::clamp(static_cast<int>(f.pixel.x() * kGrid / width), 0, kGrid - 1);
    const int cy = std::clamp(static_cast<int>(f.pixel.y() * kGrid / height), 0, kGrid - 1);
    cell[cy][cx] = true;
    if (f.track_length >= 2) tracked[cy][cx] = true;
    now[f.id] = f.track_length;
  }
  int n = 0, n_tracked = 0;
  for (int y = 0; y < kGrid; ++y)
    for (int x = 0; x < kGrid; ++x) {
      n += cell[y][x];
      n_tracked += tracked[y][x];
      cell_frames_[static_cast<std::size_t>(y) * kGrid + x] += cell[y][x];
    }
  occupancy_.push_back(n / static_cast<double>(kGrid * kGrid));
  occupancy_tracked_.push_back(n_tracked / static_cast<double>(kGrid * kGrid));
  // Tracks that ended: their last length.
  for (const auto& [id, len] : alive_)
    if (!now.count(id)) track_lengths_.push_back(len);
  alive_ = std::move(now);
}

void TrackQuality::finish() {
  for (const auto& [id, len] : alive_) track_lengths_.push_back(len);
  alive_.clear();
}

void TrackQuality::addTrackErrors(const CameraFeatures& prev, const CameraFeatures& curr, const RangeImage& range,
                                  const Pose& T_wc_prev, const Pose& T_wc_curr, const CameraModel& model) {
  std::unordered_map<std::uint64_t, const Feature*> before;
  for (const auto& f : prev.features) before[f.id] = &f;
  const Pose T_curr_prev = T_wc_curr.inverse() * T_wc_prev;
  const Pose T_curr_world = T_wc_curr.inverse();
  std::map<std::uint64_t, Start> anchors;  // the tracks still alive keep theirs
  for (const auto& f : curr.features) {
    const auto it = before.find(f.id);
    if (it == before.end()) continue;
    const Feature& p = *it->second;
    // Drift: against the true point under the track's first observation (tracks whose first
    // pixel has no unambiguous range are left out).
    std::optional<Start> start;
    if (auto a = anchors_.find(f.id); a != anchors_.end()) {
      start = a->second;
    } else if (p.track_length <= 1) {
      if (const auto r0 = range.at(p.pixel))
        if (const auto b0 = model.unproject(p.pixel)) start = Start{T_wc_prev * (*b0 * *r0), p.pixel};
    }
    if (start) {
      anchors[f.id] = *start;
      if (const auto truth = model.project(T_curr_world * start->world); truth && model.inImage(*truth)) {
        const Vec2 e = f.pixel - *truth, moved = *truth - start->truth0;
        drift_.push_back(e.norm());
        if (moved.norm() > 5.0) lag_.push_back(e.dot(moved) / moved.squaredNorm());
      }
    }
    const auto r = range.at(p.pixel);
    if (!r) continue;
    const auto b = model.unproject(p.pixel);
    if (!b) continue;
    const auto truth = model.project(T_curr_prev * (*b * *r));
    if (!truth || !model.inImage(*truth)) continue;
    errors_.push_back((f.pixel - *truth).norm());
  }
  anchors_ = std::move(anchors);
}

TrackQuality::Lag TrackQuality::trackLag() const {
  Lag l;
  l.count = lag_.size();
  if (lag_.empty()) return l;
  for (double v : lag_) {
    l.mean_fraction += v;
    l.behind_share += v < -0.1;
    l.ahead_share += v > 0.1;
  }
  const double n = static_cast<double>(lag_.size());
  l.mean_fraction /= n;
  l.behind_share /= n;
  l.ahead_share /= n;
  return l;
}

double TrackQuality::outlierRate(double threshold_px) const {
  if (errors_.empty()) return 0.0;
  const auto n = std::count_if(errors_.begin(), errors_.end(), [&](double e) { return e > threshold_px; });
  return static_cast<double>(n) / static_cast<double>(errors_.size());
}

}  // namespace mcvio
