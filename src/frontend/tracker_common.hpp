#pragma once
// Pieces shared by the tracker backends (private to the front-end).
#include <algorithm>
#include <cmath>
#include <vector>

#include "mcvio/frontend/tracker.hpp"

namespace mcvio::frontend_detail {

/// The camera model's valid region (if enabled) and the user's mask, combined; empty when
/// every pixel is usable.
std::vector<std::uint8_t> combinedMask(const TrackerSetup& setup);

/// Inside the image (1 px margin) and on a usable mask pixel.
inline bool usable(const std::vector<std::uint8_t>& mask, const CameraModel& cam, const Vec2& px) {
  if (!cam.inImage(px, 1.0)) return false;
  if (mask.empty()) return true;
  const int x = static_cast<int>(std::lround(px.x())), y = static_cast<int>(std::lround(px.y()));
  return mask[static_cast<std::size_t>(y) * cam.width() + x] != 0;
}

/// Wall and thread-CPU time since construction, written into a tracker's output.
struct TrackTimer {
  double wall0 = wallMs(), cpu0 = threadCpuMs();
  void stamp(CameraFeatures& out) const {
    out.wall_ms = wallMs() - wall0;
    out.cpu_ms = threadCpuMs() - cpu0;
  }
};

/// A tracked feature's step to its new pixel and bearing: velocity over `dt` (0 at the first
/// frame), one more frame of track.
inline Feature advanced(Feature f, const Vec2& px, const Vec3& bearing, double dt) {
  f.velocity = dt > 0 ? Vec2((px - f.pixel) / dt) : Vec2::Zero();
  f.pixel = px;
  f.bearing = bearing;
  ++f.track_length;
  return f;
}

/// A new feature at `px` with a fresh id, if the camera model has a ray there.
inline bool addNewFeature(std::vector<Feature>& features, CameraFeatures& out, FeatureIdSource& ids, const CameraModel& cam,
                          const Vec2& px) {
  const auto b = cam.unproject(px);
  if (!b) return false;
  Feature f;
  f.id = ids.next(out.camera);
  f.pixel = px;
  f.bearing = *b;
  features.push_back(f);
  ++out.new_features;
  return true;
}

/// Points bucketed in cells of the minimum distance, to ask "is any point closer than d?".
class DistanceGrid {
 public:
  DistanceGrid(double d, int width, int height)
      : d_(std::max(d, 1.0)), cols_(static_cast<int>(width / d_) + 1), rows_(static_cast<int>(height / d_) + 1),
        cells_(static_cast<std::size_t>(cols_) * rows_) {}
  void add(const Vec2& p) { cells_[index(cell(p.x(), cols_), cell(p.y(), rows_))].push_back(p); }
  bool near(const Vec2& p) const {
    const int cx = cell(p.x(), cols_), cy = cell(p.y(), rows_);
    for (int y = std::max(0, cy - 1); y <= std::min(rows_ - 1, cy + 1); ++y)
      for (int x = std::max(0, cx - 1); x <= std::min(cols_ - 1, cx + 1); ++x)
        for (const Vec2& q : cells_[index(x, y)])
          if ((q - p).squaredNorm() < d_ * d_) return true;
    return false;
  }

 private:
  int cell(double v, int n) const { return std::clamp(static_cast<int>(v / d_), 0, n - 1); }
  std::size_t index(int x, int y) const { return static_cast<std::size_t>(y) * cols_ + x; }
  double d_;
  int cols_, rows_;
  std::vector<std::vector<Vec2>> cells_;
};

/// Longest tracks first; a track within `min_distance` of a longer one is dropped.
inline void thinByDistance(std::vector<Feature>& features, double min_distance, int width, int height) {
  if (min_distance <= 0) return;
  std::stable_sort(features.begin(), features.end(),
                   [](const Feature& a, const Feature& b) { return a.track_length > b.track_length; });
  DistanceGrid grid(min_distance, width, height);
  std::vector<Feature> kept;
  kept.reserve(features.size());
  for (const auto& f : features) {
    if (grid.near(f.pixel)) continue;
    grid.add(f.pixel);
    kept.push_back(f);
  }
  features.swap(kept);
}

}  // namespace mcvio::frontend_detail
