#pragma once
// Point-cloud accuracy (the paper's Table IV): an estimated landmark cloud against the
// ground-truth map, after bringing it into the map's frame with the trajectory alignment and
// optionally refining with point-to-point ICP. Nearest neighbours come from a k-d tree.
#include "mcvio/eval/trajectory_eval.hpp"
#include "mcvio/io/point_cloud_io.hpp"

namespace mcvio::eval {

struct CloudResult {
  std::size_t points = 0;      ///< points in the estimated cloud
  std::size_t registered = 0;  ///< points whose nearest map point is within max_dist
  Stats distance;              ///< over the registered points [m]
  Similarity transform;        ///< cloud -> map, initial alignment (and ICP) applied
  int icp_iterations = 0;
  double map_spacing_m = 0;    ///< median distance between neighbouring map points (with normals; else 0)
  double search_radius_m = 0;  ///< how far from a point the map samples that may register it lie
};

/// Median distance from a map point to its nearest neighbour (over at most ~2000 of them).
double mapSpacing(const PointCloud& map);

/// `initial` maps cloud coordinates into the map frame (e.g. the trajectory alignment). When
/// the map has normals (the simulator writes them), a point's distance is to the surface: the
/// smallest distance to the planes of its four nearest map samples within max_dist + 2 x the
/// map's spacing; without normals, to the nearest map point. A point is registered when that
/// distance is at most max_dist. ICP is point-to-plane with normals, point-to-point without.
CloudResult evaluateCloud(const PointCloud& map, const PointCloud& cloud, const Similarity& initial, double max_dist, bool icp);

/// A run's landmark, with the time of the window frame it is anchored in.
struct TimedPoint {
  Timestamp t = 0;
  Vec3 p = Vec3::Zero();
};

struct RunCloudResult {
  CloudResult estimated;      ///< as the run left them: its own map, drift included
  CloudResult after_icp;      ///< after one rigid correction of them all (ICP): the map's shape
  std::size_t unaligned = 0;  ///< points in no aligned stretch, left out of both
};

/// The landmarks of a run against the map. An estimator that resets starts a new world frame
/// each time, so each point is taken into the map's frame by the alignment of the stretch
/// (`evaluateStretches`) whose poses span its time; points in no evaluated stretch are left out
/// and counted. Both evaluations share the map's k-d tree.
/// Throws mcvio::Error when no point is left.
RunCloudResult evaluateRunCloud(const PointCloud& map, const std::vector<TimedPoint>& points, const StretchedEval& ev,
                                double max_dist);

}  // namespace mcvio::eval
