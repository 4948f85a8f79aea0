#pragma once
// The landmarks of the sliding window, keyed by feature id (ids are unique over all cameras):
// each one's observations per window frame, its inverse depth along the bearing in its host
// (first observing) frame of its own camera, and multi-view triangulation from bearings.
#include <cstdint>
#include <functional>
#include <optional>
#include <unordered_map>
#include <vector>

#include "mcvio/core/geometry.hpp"
#include "mcvio/core/time.hpp"

namespace mcvio {

struct Observation {
  std::uint64_t frame = 0;        ///< window frame id
  Timestamp t_image = 0;          ///< the image's time on the IMU clock (with the configured offset)
  Vec3 bearing = Vec3::Zero();    ///< unit, camera frame
  Vec2 pixel = Vec2::Zero();
  Vec3 velocity = Vec3::Zero();   ///< bearing velocity [1/s] from the previous observation
};

struct Landmark {
  std::uint64_t id = 0;
  int camera = 0;                 ///< camera slot in the estimator
  std::vector<Observation> obs;   ///< in frame order; obs.front() is the host
  double inv_depth = 0.0;         ///< 1 / distance along the host bearing (valid if has_depth)
  bool has_depth = false;
};

/// Camera pose in the world for (window frame id, camera slot).
using CameraPoseFn = std::function<Pose(std::uint64_t frame, int camera)>;

/// Least-squares intersection of rays (camera poses in the world, unit bearings in the
/// cameras): minimises the sum of |b_k x R_k^T (X - p_k)|^2, i.e. each ray's perpendicular
/// distance. nullopt when the rays are (nearly) parallel.
std::optional<Vec3> triangulateRays(const std::vector<Pose>& T_world_cam, const std::vector<Vec3>& bearings);

class FeatureManager {
 public:
  struct Limits {
    double min_depth = 0.1, max_depth = 100.0;
    double min_parallax_rad = 0.004;  ///< largest angle between the rays, rotation removed
    double max_ray_error_rad = 0.01;  ///< each observation's angle to the triangulated point
  };

  /// Records a feature seen by `camera` in window frame `frame`.
  void add(std::uint64_t frame, int camera, std::uint64_t id, const Vec3& bearing, const Vec2& pixel, Timestamp t_image);
  /// Removes a frame's observations. A landmark hosted there moves to its next observation,
  /// keeping its 3-D point (depth re-expressed through `pose`); one left without
  /// observations is removed.
  void removeFrame(std::uint64_t frame, const CameraPoseFn& pose);
  /// Triangulates landmarks without depth seen in at least two frames.
  int triangulate(const CameraPoseFn& pose, const Limits& limits);
  void erase(std::uint64_t id) { landmarks_.erase(id); }
  void clear() { landmarks_.clear(); }

  /// World point of a landmark with depth.
  Vec3 worldPoint(const Landmark& l, const CameraPoseFn& pose) const;

  std::unordered_map<std::uint64_t, Landmark>& landmarks() { return landmarks_; }
  const std::unordered_map<std::uint64_t, Landmark>& landmarks() const { return landmarks_; }

 private:
  std::unordered_map<std::uint64_t, Landmark> landmarks_;
};

}  // namespace mcvio
