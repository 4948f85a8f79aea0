#pragma once
// Pieces shared by the tracker backends (private to the front-end).
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <utility>
#include <vector>

#include "mcvio/frontend/tracker.hpp"

namespace mcvio::frontend_detail {

/// The camera model's valid region (if enabled) and the user's mask, combined; empty when
/// every pixel is usable.
std::vector<std::uint8_t> combinedMask(const TrackerSetup& setup);

/// `mask` (width x height, empty = all usable) with every pixel within `radius` (Chebyshev)
/// of an unusable one made unusable: a patch that reaches into masked pixels (the black
/// ring outside a fisheye's image circle, the rig's own body) holds content that does not
/// move with the scene, and a tracker matching it lags behind the point. Pixels outside the
/// image count as usable (the image border has its own checks).
std::vector<std::uint8_t> erodedMask(std::vector<std::uint8_t> mask, int width, int height, int radius);

/// Where a tracked point may be: inside the image (1 px margin) and on a usable pixel of the
/// mask (width x height, empty = all usable). A mask row whose usable pixels are one run (a
/// fisheye's image circle, most masks) is kept as the run's ends, so that the test reads a
/// table that stays in cache instead of a byte of an image-sized mask that does not (the
/// helmet's ~130 tracks: ~25 us a frame); other rows are looked up in the mask.
class UsableArea {
 public:
  UsableArea() = default;
  UsableArea(std::vector<std::uint8_t> mask, int width, int height) : mask_(std::move(mask)), width_(width) {
    if (mask_.empty()) return;
    rows_.resize(static_cast<std::size_t>(height));
    for (int y = 0; y < height; ++y) {
      const std::uint8_t* row = mask_.data() + static_cast<std::size_t>(y) * width;
      int lo = 0, hi = width - 1;
      while (lo < width && !row[lo]) ++lo;
      while (hi >= lo && !row[hi]) --hi;
      bool one_run = true;  // every pixel between the first usable one and the last is usable
      for (int x = lo; x <= hi && one_run; ++x) one_run = row[x] != 0;
      rows_[static_cast<std::size_t>(y)] = {lo, hi, one_run};  // an empty row: lo > hi
    }
  }
  bool contains(const CameraModel& cam, const Vec2& px) const {
    if (!cam.inImage(px, 1.0)) return false;
    if (mask_.empty()) return true;
    const int x = static_cast<int>(std::lround(px.x())), y = static_cast<int>(std::lround(px.y()));
    const Row& r = rows_[static_cast<std::size_t>(y)];
    if (r.one_run) return x >= r.lo && x <= r.hi;
    return mask_[static_cast<std::size_t>(y) * width_ + x] != 0;
  }

 private:
  struct Row {
    int lo, hi;
    bool one_run;
  };
  std::vector<std::uint8_t> mask_;
  std::vector<Row> rows_;
  int width_ = 0;
};

/// Values by feature id: open addressing with linear probing, rebuilt from a list of
/// (id, value) pairs. The anchors' two lookups per track and frame went through binary
/// searches before (with the sorted merge that freed slots, 22 us a frame of host time); a
/// rebuild is a clear and one insert per pair, and the table keeps its memory.
class IdTable {
 public:
  void rebuild(const std::vector<std::pair<std::uint64_t, int>>& pairs) {
    std::size_t size = 64;
    while (size < 2 * pairs.size()) size *= 2;
    keys_.assign(size, kEmpty);
    values_.resize(size);
    mask_ = size - 1;
    for (const auto& [id, value] : pairs) {
      std::size_t h = hash(id);
      while (keys_[h] != kEmpty) h = (h + 1) & mask_;
      keys_[h] = id;
      values_[h] = value;
    }
  }
  /// The value stored for `id`, or -1.
  int find(std::uint64_t id) const {
    if (keys_.empty()) return -1;
    for (std::size_t h = hash(id);; h = (h + 1) & mask_) {
      if (keys_[h] == id) return values_[h];
      if (keys_[h] == kEmpty) return -1;
    }
  }

 private:
  static constexpr std::uint64_t kEmpty = ~std::uint64_t{0};  // ids never reach it
  std::size_t hash(std::uint64_t id) const {
    return static_cast<std::size_t>((id * 0x9E3779B97F4A7C15ull) >> 32) & mask_;  // Fibonacci hashing
  }
  std::vector<std::uint64_t> keys_;
  std::vector<int> values_;
  std::size_t mask_ = 0;
};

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

/// Points bucketed in cells of the minimum distance d, to ask "is any point closer than d?".
/// Every point is stored in the 3 x 3 cells around its own, so that a query reads one cell's
/// list instead of nine (detection asks ~900 times a frame against ~130 tracks; adding a
/// point writes nine slots). A cell holds kSlots points as floats, x and y apart, and a query
/// tests them four at a time without a branch per point: the tracker's queries come in no
/// order a branch predictor can learn, and a loop that stopped at the first close point
/// mispredicted its way to ~27 ns a query (BM_DistanceGridSpaced); testing all 16 slots
/// whatever the count cost more than the branch on the count saves. Points kept d
/// apart, as the tracker's are, put at most 16 in a 3d x 3d neighbourhood; a shared overflow
/// list (doubles) takes the rest. `clear()` frees nothing, so a grid kept by a tracker
/// allocates nothing once warm. Cells are at least 8 px: any size from d up answers the same,
/// and a distance of a pixel or two would otherwise make the grid tens of megabytes.
///
/// Float coordinates: the tracker's pixels are floats (LK's and Harris' results), which a
/// float holds exactly, and a squared distance in float is off by at most ~1e-4 px^2 near
/// d = 30 px, so an answer can differ from the exact one only for a point within ~2e-6 px of
/// the distance d.
class DistanceGrid {
 public:
  DistanceGrid(double d, int width, int height)
      : d_(std::max(d, 1.0)), d2_(d_ * d_), d2f_(static_cast<float>(d2_)), inv_cell_(1.0 / std::max(d_, kMinCell)),
        cols_(static_cast<int>(width * inv_cell_) + 1), rows_(static_cast<int>(height * inv_cell_) + 1),
        count_(static_cast<std::size_t>(cols_) * rows_, 0), cells_(count_.size()) {}
  void clear() {
    std::fill(count_.begin(), count_.end(), 0);
    overflow_.clear();
  }
  void add(const Vec2& p) {
    const int cx = cell(p.x(), cols_), cy = cell(p.y(), rows_);
    const float x = static_cast<float>(p.x()), y = static_cast<float>(p.y());
    bool overflowed = false;
    for (int r = std::max(0, cy - 1); r <= std::min(rows_ - 1, cy + 1); ++r)
      for (int c = std::max(0, cx - 1); c <= std::min(cols_ - 1, cx + 1); ++c) {
        const std::size_t i = index(c, r);
        const int k = count_[i]++;
        if (k < kSlots)
          cells_[i].x[k] = x, cells_[i].y[k] = y;
        else
          overflowed = true;
      }
    if (overflowed) overflow_.push_back(p);
  }
  bool near(const Vec2& p) const {
    const std::size_t i = index(cell(p.x(), cols_), cell(p.y(), rows_));
    const Cell& c = cells_[i];
    const F4 qx = static_cast<float>(p.x()) - F4{}, qy = static_cast<float>(p.y()) - F4{}, d2 = d2f_ - F4{};
    const I4 n = count_[i] - I4{};
    I4 hit = {};
    const int stored = std::min(count_[i], kSlots);
    for (int k = 0; k < stored; k += 4) {
      F4 x, y;
      std::memcpy(&x, c.x + k, sizeof x);
      std::memcpy(&y, c.y + k, sizeof y);
      const F4 dx = x - qx, dy = y - qy;
      const I4 lane = I4{0, 1, 2, 3} + k;
      hit |= (dx * dx + dy * dy < d2) & (lane < n);
    }
    std::uint64_t h[2];
    std::memcpy(h, &hit, sizeof h);
    if ((h[0] | h[1]) != 0) return true;
    if (count_[i] > kSlots)
      for (const Vec2& q : overflow_)
        if ((q - p).squaredNorm() < d2_) return true;
    return false;
  }

 private:
  // Four lanes: one SSE or NEON register, so the header's callers need no wider target.
  typedef float F4 __attribute__((vector_size(16)));
  typedef std::int32_t I4 __attribute__((vector_size(16)));
  static constexpr int kSlots = 16;
  static constexpr double kMinCell = 8.0;
  struct alignas(64) Cell {
    float x[kSlots] = {}, y[kSlots] = {};  // zero, not garbage, in slots never written
  };
  int cell(double v, int n) const { return std::clamp(static_cast<int>(v * inv_cell_), 0, n - 1); }
  std::size_t index(int x, int y) const { return static_cast<std::size_t>(y) * cols_ + x; }
  double d_, d2_;
  float d2f_;
  double inv_cell_;
  int cols_, rows_;
  std::vector<int> count_;  // points whose 3 x 3 neighbourhood holds each cell, overflow included
  std::vector<Cell> cells_;
  std::vector<Vec2> overflow_;
};

/// Track lengths up to which thinByDistance orders tracks by counting.
inline constexpr int kCountedLengths = 256;

/// Longest tracks first (ties in their order); a track within the grid's distance of a longer
/// one is dropped. `grid` is cleared first; `order` and `kept` are scratch.
inline void thinByDistance(std::vector<Feature>& features, DistanceGrid& grid, std::vector<std::uint32_t>& order,
                           std::vector<Feature>& kept) {
  // Longest first, ties in their order: a counting sort by length, which gives the order a
  // sort by length with the index as tie-break gives, without its ~1,100 mispredicted
  // comparisons for 150 tracks. Lengths spread wider than the counts (a static scene's
  // tracks can live for thousands of frames) take the sort.
  int longest = std::numeric_limits<int>::min(), shortest = std::numeric_limits<int>::max();
  for (const Feature& f : features) longest = std::max(longest, f.track_length), shortest = std::min(shortest, f.track_length);
  order.resize(features.size());
  if (features.empty() || static_cast<long>(longest) - shortest < kCountedLengths) {
    std::uint32_t starts[kCountedLengths + 1] = {};  // by longest - length: first the counts, then where each starts
    for (const Feature& f : features) ++starts[longest - f.track_length + 1];
    for (int k = 1; k <= kCountedLengths; ++k) starts[k] += starts[k - 1];
    for (std::size_t i = 0; i < features.size(); ++i)
      order[starts[longest - features[i].track_length]++] = static_cast<std::uint32_t>(i);
  } else {
    for (std::size_t i = 0; i < order.size(); ++i) order[i] = static_cast<std::uint32_t>(i);
    // std::sort with the index as tie-break is the stable order without stable_sort's buffer.
    std::sort(order.begin(), order.end(), [&](std::uint32_t a, std::uint32_t b) {
      return features[a].track_length != features[b].track_length ? features[a].track_length > features[b].track_length : a < b;
    });
  }
  grid.clear();
  kept.clear();
  for (const std::uint32_t i : order) {
    const Feature& f = features[i];
    if (grid.near(f.pixel)) continue;
    grid.add(f.pixel);
    kept.push_back(f);
  }
  features.swap(kept);
}

inline void thinByDistance(std::vector<Feature>& features, double min_distance, int width, int height) {
  if (min_distance <= 0) return;
  DistanceGrid grid(min_distance, width, height);
  std::vector<std::uint32_t> order;
  std::vector<Feature> kept;
  thinByDistance(features, grid, order, kept);
}

}  // namespace mcvio::frontend_detail
