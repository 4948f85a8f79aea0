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
};

/// `initial` maps cloud coordinates into the map frame (e.g. the trajectory alignment). A
/// point is registered when its nearest map point is within max_dist; its distance is to the
/// map surface through that point when the map has normals (the simulator writes them), else
/// to the point. ICP is point-to-plane with normals, point-to-point without.
CloudResult evaluateCloud(const PointCloud& map, const PointCloud& cloud, const Similarity& initial, double max_dist, bool icp);

}  // namespace mcvio::eval
