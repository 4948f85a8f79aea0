#include "mcvio/eval/cloud_eval.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <nanoflann.hpp>

#include "mcvio/core/error.hpp"

namespace mcvio::eval {

namespace {

struct CloudAdaptor {
  const std::vector<Vec3>& pts;
  std::size_t kdtree_get_point_count() const { return pts.size(); }
  double kdtree_get_pt(std::size_t i, std::size_t d) const { return pts[i][static_cast<Eigen::Index>(d)]; }
  template <class BBox>
  bool kdtree_get_bbox(BBox&) const { return false; }
};

using KdTree = nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<double, CloudAdaptor>, CloudAdaptor, 3>;

}  // namespace

namespace {

// The map's k-d tree, built once for every evaluation against that map.
struct MapTree {
  explicit MapTree(const PointCloud& m) : map(m), adaptor{m.points}, tree(3, adaptor, nanoflann::KDTreeSingleIndexAdaptorParams(10)) {
    tree.buildIndex();
  }
  const PointCloud& map;
  CloudAdaptor adaptor;
  KdTree tree;
};

double spacingOf(const MapTree& m) {
  const auto& pts = m.map.points;
  if (pts.size() < 2) return 0.0;
  // Every k-th point (at most ~2000 of them): the nearest other point's distance.
  const std::size_t step = std::max<std::size_t>(1, pts.size() / 2000);
  std::vector<double> d;
  for (std::size_t i = 0; i < pts.size(); i += step) {
    unsigned idx[2] = {0, 0};
    double d2[2] = {0, 0};
    m.tree.knnSearch(pts[i].data(), 2, idx, d2);
    d.push_back(std::sqrt(d2[1]));
  }
  return computeStats(std::move(d)).median;
}

void checkInputs(const PointCloud& map, const PointCloud& cloud, double max_dist) {
  if (map.points.empty()) throw Error("eval-cloud", "the map has no points");
  if (cloud.points.empty()) throw Error("eval-cloud", "the cloud has no points");
  if (!(max_dist > 0)) throw Error("eval-cloud", "--max-dist must be positive");
}

CloudResult evaluateOn(const MapTree& m, double spacing, const PointCloud& cloud, const Similarity& initial, double max_dist,
                       bool icp) {
  const PointCloud& map = m.map;
  CloudResult r;
  r.points = cloud.points.size();
  r.transform = initial;
  // With normals in the map the distance is to the surface (point-to-plane), independent of
  // how densely the map is sampled; without, to the nearest map point. A point on the
  // surface of a map sampled every 16 cm lies up to ~11 cm from every sample, so with
  // normals the samples searched reach max_dist + 2 x the map's spacing, and of the nearest
  // four within that the one whose plane is closest gives the distance (near an edge the
  // nearest sample may be on the other face).
  const bool planes = map.normals.size() == map.points.size();
  r.map_spacing_m = planes ? spacing : 0.0;
  r.search_radius_m = planes ? max_dist + 2.0 * r.map_spacing_m : max_dist;
  const double reach2 = r.search_radius_m * r.search_radius_m;
  constexpr std::size_t kNeighbours = 4;
  // The map sample that registers q and its distance, or false when none is close enough.
  auto match = [&](const Vec3& q, std::size_t& best, double& dist) {
    unsigned idx[kNeighbours];
    double d2[kNeighbours];
    const std::size_t n = m.tree.knnSearch(q.data(), planes ? kNeighbours : 1, idx, d2);
    dist = std::numeric_limits<double>::infinity();
    for (std::size_t k = 0; k < n; ++k) {
      if (d2[k] > reach2) break;  // sorted by distance
      const double e = planes ? std::abs(map.normals[idx[k]].dot(q - map.points[idx[k]])) : std::sqrt(d2[k]);
      if (e < dist) dist = e, best = idx[k];
    }
    return dist <= max_dist;
  };
  if (icp && planes) {
    // Point-to-plane ICP (linearised rotation), composed onto the initial similarity.
    for (int it = 0; it < 50; ++it) {
      Eigen::Matrix<double, 6, 6> A = Eigen::Matrix<double, 6, 6>::Zero();
      Eigen::Matrix<double, 6, 1> b = Eigen::Matrix<double, 6, 1>::Zero();
      std::size_t used = 0;
      for (const auto& p : cloud.points) {
        const Vec3 q = r.transform.apply(p);
        std::size_t idx = 0;
        double e;
        if (!match(q, idx, e)) continue;
        const Vec3& nrm = map.normals[idx];
        Eigen::Matrix<double, 6, 1> row;
        row << q.cross(nrm), nrm;
        A += row * row.transpose();
        b += row * nrm.dot(map.points[idx] - q);
        ++used;
      }
      if (used < 6) break;
      const Eigen::Matrix<double, 6, 1> x = A.ldlt().solve(b);
      const Pose step(so3::expQuat(x.head<3>()), x.tail<3>());
      r.transform.T = step * r.transform.T;
      ++r.icp_iterations;
      if (x.norm() < 1e-9) break;
    }
  } else if (icp) {
    // Point-to-point ICP on the pairs within max_dist, composed onto the initial similarity
    // (the scale stays the trajectory alignment's).
    for (int it = 0; it < 200; ++it) {
      std::vector<Vec3> src, dst;
      for (const auto& p : cloud.points) {
        const Vec3 q = r.transform.apply(p);
        std::size_t idx = 0;
        double e;
        if (match(q, idx, e)) src.push_back(q), dst.push_back(map.points[idx]);
      }
      if (src.size() < 3) break;
      const Similarity step = umeyama(src, dst, false);
      // p -> R_s (s R p + t) + t_s: rotation and translation compose, the scale stays.
      r.transform.T = step.T * r.transform.T;
      ++r.icp_iterations;
      if (step.T.p().norm() < 1e-7 && quat::angularDistance(step.T.q(), Quat::Identity()) < 1e-8) break;
    }
  }
  std::vector<double> d;
  for (const auto& p : cloud.points) {
    std::size_t idx = 0;
    double e;
    if (match(r.transform.apply(p), idx, e)) d.push_back(e);
  }
  r.registered = d.size();
  r.distance = computeStats(d);
  return r;
}

}  // namespace

double mapSpacing(const PointCloud& map) { return spacingOf(MapTree(map)); }

CloudResult evaluateCloud(const PointCloud& map, const PointCloud& cloud, const Similarity& initial, double max_dist, bool icp) {
  checkInputs(map, cloud, max_dist);
  const MapTree m(map);
  const bool planes = map.normals.size() == map.points.size();
  return evaluateOn(m, planes ? spacingOf(m) : 0.0, cloud, initial, max_dist, icp);
}

RunCloudResult evaluateRunCloud(const PointCloud& map, const std::vector<TimedPoint>& points, const StretchedEval& ev,
                                double max_dist) {
  RunCloudResult r;
  PointCloud aligned;
  for (const auto& tp : points) {
    if (const Stretch* st = stretchAt(ev.stretches, tp.t)) aligned.points.push_back(st->result.ate.align.apply(tp.p));
    else ++r.unaligned;
  }
  if (aligned.points.empty())
    throw Error("eval-cloud", fmt::format("none of the {} points lies in an aligned stretch of the trajectory", points.size()));
  checkInputs(map, aligned, max_dist);
  const MapTree m(map);
  const double spacing = map.normals.size() == map.points.size() ? spacingOf(m) : 0.0;
  r.estimated = evaluateOn(m, spacing, aligned, Similarity{}, max_dist, false);
  r.after_icp = evaluateOn(m, spacing, aligned, Similarity{}, max_dist, true);
  return r;
}

}  // namespace mcvio::eval
