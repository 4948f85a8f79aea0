#include "mcvio/eval/cloud_eval.hpp"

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

CloudResult evaluateCloud(const PointCloud& map, const PointCloud& cloud, const Similarity& initial, double max_dist, bool icp) {
  if (map.points.empty()) throw Error("eval-cloud", "the map has no points");
  if (cloud.points.empty()) throw Error("eval-cloud", "the cloud has no points");
  CloudAdaptor adaptor{map.points};
  KdTree tree(3, adaptor, nanoflann::KDTreeSingleIndexAdaptorParams(10));
  tree.buildIndex();
  CloudResult r;
  r.points = cloud.points.size();
  r.transform = initial;
  auto nearest = [&](const Vec3& q, std::size_t& idx, double& d2) {
    unsigned i = 0;  // nanoflann 1.4's default index type
    tree.knnSearch(q.data(), 1, &i, &d2);
    idx = i;
  };
  const double max2 = max_dist * max_dist;
  // With normals in the map the distance is to the surface through the nearest map point
  // (point-to-plane), independent of how densely the map is sampled; without, to the point.
  const bool planes = map.normals.size() == map.points.size();
  auto distance = [&](const Vec3& q, std::size_t idx, double d2) {
    return planes ? std::abs(map.normals[idx].dot(q - map.points[idx])) : std::sqrt(d2);
  };
  if (icp && planes) {
    // Point-to-plane ICP (linearised rotation), composed onto the initial similarity.
    for (int it = 0; it < 50; ++it) {
      Eigen::Matrix<double, 6, 6> A = Eigen::Matrix<double, 6, 6>::Zero();
      Eigen::Matrix<double, 6, 1> b = Eigen::Matrix<double, 6, 1>::Zero();
      std::size_t used = 0;
      for (const auto& p : cloud.points) {
        const Vec3 q = r.transform.apply(p);
        std::size_t idx;
        double d2;
        nearest(q, idx, d2);
        if (d2 > max2) continue;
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
        std::size_t idx;
        double d2;
        nearest(q, idx, d2);
        if (d2 <= max2) src.push_back(q), dst.push_back(map.points[idx]);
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
    std::size_t idx;
    double d2;
    const Vec3 q = r.transform.apply(p);
    nearest(q, idx, d2);
    if (d2 <= max2) d.push_back(distance(q, idx, d2));
  }
  r.registered = d.size();
  r.distance = computeStats(d);
  return r;
}

}  // namespace mcvio::eval
