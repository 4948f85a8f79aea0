#include "mcvio/estimator/feature_manager.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <algorithm>

namespace mcvio {

std::optional<Vec3> triangulateRays(const std::vector<Pose>& T_world_cam, const std::vector<Vec3>& bearings) {
  Mat3 H = Mat3::Zero();
  Vec3 g = Vec3::Zero();
  for (std::size_t k = 0; k < bearings.size(); ++k) {
    // The projector orthogonal to the world ray: (I - d d^T) = [d]x^T [d]x for a unit d.
    const Vec3 d = (T_world_cam[k].q() * bearings[k]).normalized();
    const Mat3 A = Mat3::Identity() - d * d.transpose();
    H += A;
    g += A * T_world_cam[k].p();
  }
  Eigen::SelfAdjointEigenSolver<Mat3> es(H);
  // Parallel rays leave one direction (along them) without information.
  if (!(es.eigenvalues()[0] > 1e-9 * std::max(1.0, es.eigenvalues()[2]))) return std::nullopt;
  const Vec3 X = H.ldlt().solve(g);
  if (!X.allFinite()) return std::nullopt;
  return X;
}

void FeatureManager::add(std::uint64_t frame, int camera, std::uint64_t id, const Vec3& bearing, const Vec2& pixel,
                         Timestamp t_image) {
  auto [it, fresh] = landmarks_.try_emplace(id);
  Landmark& l = it->second;
  if (fresh) {
    l.id = id;
    l.camera = camera;
  }
  Observation o{frame, t_image, bearing, pixel, Vec3::Zero()};
  if (!l.obs.empty()) {
    const Observation& prev = l.obs.back();
    const double dt = toSeconds(t_image - prev.t_image);
    if (dt > 1e-4 && dt < 0.5) o.velocity = (bearing - prev.bearing) / dt;
  }
  l.obs.push_back(o);
  // The newest observation has a backward difference; the one before it now gets the
  // central difference (the velocity at its own time), the first one the forward one.
  const std::size_t n = l.obs.size();
  if (n == 2) l.obs.front().velocity = o.velocity;
  if (n >= 3) {
    const Observation& a = l.obs[n - 3];
    const double dt = toSeconds(t_image - a.t_image);
    if (dt > 1e-4 && dt < 1.0) l.obs[n - 2].velocity = (bearing - a.bearing) / dt;
  }
}

Vec3 FeatureManager::worldPoint(const Landmark& l, const CameraPoseFn& pose) const {
  return pose(l.obs.front().frame, l.camera) * (l.obs.front().bearing / l.inv_depth);
}

void FeatureManager::removeFrame(std::uint64_t frame, const CameraPoseFn& pose) {
  for (auto it = landmarks_.begin(); it != landmarks_.end();) {
    Landmark& l = it->second;
    auto o = std::find_if(l.obs.begin(), l.obs.end(), [&](const Observation& x) { return x.frame == frame; });
    if (o == l.obs.end()) {
      ++it;
      continue;
    }
    if (o == l.obs.begin() && l.obs.size() > 1 && l.has_depth) {
      // Re-host: the same 3-D point, as a distance along the new host's bearing.
      const Vec3 X = worldPoint(l, pose);
      const Observation& next = l.obs[1];
      const Vec3 x_c = pose(next.frame, l.camera).inverse() * X;
      const double along = x_c.dot(next.bearing);
      if (along > 1e-3) {
        l.inv_depth = 1.0 / x_c.norm();
      } else {
        l.has_depth = false;
      }
    }
    l.obs.erase(o);
    if (l.obs.empty()) {
      it = landmarks_.erase(it);
    } else {
      ++it;
    }
  }
}

int FeatureManager::triangulate(const CameraPoseFn& pose, const Limits& limits) {
  int made = 0;
  std::vector<Pose> poses;
  std::vector<Vec3> bearings;
  for (auto& [id, l] : landmarks_) {
    if (l.has_depth || l.obs.size() < 2) continue;
    poses.clear();
    bearings.clear();
    for (const auto& o : l.obs) {
      poses.push_back(pose(o.frame, l.camera));
      bearings.push_back(o.bearing);
    }
    // Parallax: the largest angle between the host ray and another ray, both in the world.
    const Vec3 d0 = poses.front().q() * bearings.front();
    double parallax = 0;
    for (std::size_t k = 1; k < poses.size(); ++k)
      parallax = std::max(parallax, std::acos(std::clamp(d0.dot(poses[k].q() * bearings[k]), -1.0, 1.0)));
    if (parallax < limits.min_parallax_rad) continue;
    const auto X = triangulateRays(poses, bearings);
    if (!X) continue;
    bool ok = true;
    for (std::size_t k = 0; k < poses.size() && ok; ++k) {
      const Vec3 x_c = poses[k].inverse() * *X;
      const double dist = x_c.norm();
      if (!(dist > limits.min_depth && dist < limits.max_depth)) ok = false;
      else if (std::acos(std::clamp(x_c.dot(bearings[k]) / dist, -1.0, 1.0)) > limits.max_ray_error_rad) ok = false;
    }
    if (!ok) continue;
    l.inv_depth = 1.0 / (poses.front().inverse() * *X).norm();
    l.has_depth = true;
    ++made;
  }
  return made;
}

}  // namespace mcvio
