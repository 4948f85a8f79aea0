#include "mcvio/loop/loop_closer.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace mcvio {

LoopCloser::LoopCloser(const LoopOptions& options, std::vector<Pose> T_body_cam)
    : o_(options), T_body_cam_(std::move(T_body_cam)), graph_([&] {
        PoseGraphOptions g;
        g.odometry_sigma_per_m = options.odometry_sigma_per_m;
        g.odometry_sigma_yaw_per_m = options.odometry_sigma_yaw_deg_per_m * M_PI / 180;
        g.loop_sigma_m = options.loop_sigma_m;
        g.loop_sigma_yaw_rad = options.loop_sigma_yaw_deg * M_PI / 180;
        return g;
      }()) {}

std::optional<LoopClosure> LoopCloser::add(const LoopKeyframe& kf) {
  const int q = graph_.addNode(kf.t, kf.T_world_body);
  travelled_m_.push_back(
      database_.empty() ? 0.0 : travelled_m_.back() + (kf.T_world_body.p() - database_.back().origin).norm());

  // Candidates: old enough, near where the corrected graph puts this keyframe.
  const Vec3 here = graph_.pose(q).p();
  std::vector<std::pair<double, int>> near;
  for (int k = 0; k < q; ++k) {
    if (toSeconds(kf.t - graph_.time(k)) < o_.min_gap_s) break;
    const double d = (graph_.pose(k).p() - here).norm();
    const double radius =
        o_.search_radius_m + o_.search_radius_per_m * (travelled_m_.back() - travelled_m_[static_cast<std::size_t>(k)]);
    if (d <= radius) near.emplace_back(d, k);
  }
  std::sort(near.begin(), near.end());
  if (near.size() > static_cast<std::size_t>(o_.candidates)) near.resize(static_cast<std::size_t>(o_.candidates));

  // The query matches with all its points; the database keeps those with positions.
  std::optional<LoopClosure> found;
  for (const auto& [d, k] : near) {
    if ((found = tryCandidate(kf, q, k))) break;
  }
  Stored& stored = database_.emplace_back();
  stored.t = kf.t;
  stored.origin = kf.T_world_body.p();
  for (const auto& p : kf.points)
    if (p.has_position) {
      stored.descriptors.push_back(p.descriptor);
      stored.offsets.push_back((p.p_world - stored.origin).cast<float>());
    }
  stored.descriptors.shrink_to_fit();
  stored.offsets.shrink_to_fit();

  ++since_solve_;
  if (found) {
    closures_.push_back(*found);
    unsolved_ = true;
  }
  // The first loop at once (it corrects the search for the next ones), then at most every
  // optimize_every keyframes — also after the loops stop coming, so that the live correction
  // does not wait for the next loop.
  if (unsolved_ && (closures_.size() == 1 || since_solve_ >= o_.optimize_every)) {
    solve_ms_ += graph_.optimize();
    since_solve_ = 0;
    unsolved_ = false;
  }
  return found;
}

std::optional<LoopClosure> LoopCloser::tryCandidate(const LoopKeyframe& query, int q, int k) {
  const Stored& cand = database_[static_cast<std::size_t>(k)];
  // Matches both ways (each the other's best), the best clearly better than the second.
  const auto& qp = query.points;
  const auto& cp = cand.descriptors;
  std::vector<int> best_q(qp.size(), -1), best_q_dist(qp.size(), 1 << 20), second_q(qp.size(), 1 << 20);
  std::vector<int> best_c(cp.size(), -1), best_c_dist(cp.size(), 1 << 20);
  for (std::size_t i = 0; i < qp.size(); ++i)
    for (std::size_t j = 0; j < cp.size(); ++j) {
      const int h = hamming(qp[i].descriptor, cp[j]);
      if (h < best_q_dist[i]) {
        second_q[i] = best_q_dist[i];
        best_q_dist[i] = h;
        best_q[i] = static_cast<int>(j);
      } else if (h < second_q[i]) {
        second_q[i] = h;
      }
      if (h < best_c_dist[j]) {
        best_c_dist[j] = h;
        best_c[j] = static_cast<int>(i);
      }
    }
  std::vector<PointBearing> corr;
  for (std::size_t i = 0; i < qp.size(); ++i) {
    const int j = best_q[i];
    if (j < 0 || best_c[static_cast<std::size_t>(j)] != static_cast<int>(i)) continue;
    if (best_q_dist[i] <= o_.max_descriptor_distance && best_q_dist[i] < o_.match_ratio * second_q[i])
      corr.push_back({cand.position(static_cast<std::size_t>(j)), qp[i].bearing, qp[i].slot});
  }
  if (static_cast<int>(corr.size()) < o_.min_inliers) return std::nullopt;
  AbsolutePoseOptions po;
  po.inlier_angle_rad = o_.inlier_angle_deg * M_PI / 180;
  po.min_inliers = o_.min_inliers;
  po.seed = static_cast<std::uint64_t>(q) * 7919 + static_cast<std::uint64_t>(k);
  const auto pose = solveAbsolutePose4Dof(corr, T_body_cam_, query.T_world_body.q(), po);
  if (!pose) {
    ++rejected_;
    return std::nullopt;
  }
  // The match must agree with the odometry to within the drift the search allowed for.
  const double shift = (pose->T_world_body.p() - query.T_world_body.p()).norm();
  const double allowed = o_.search_radius_m + o_.search_radius_per_m * (travelled_m_[static_cast<std::size_t>(q)] -
                                                                        travelled_m_[static_cast<std::size_t>(k)]);
  if (shift > allowed) {
    ++rejected_;
    return std::nullopt;
  }
  graph_.addLoop(k, q, pose->T_world_body, pose->information);
  LoopClosure lc;
  lc.t = query.t;
  lc.t_match = cand.t;
  lc.matches = static_cast<int>(corr.size());
  lc.inliers = pose->inliers;
  lc.shift_m = shift;
  lc.turn_deg = headingOf(pose->T_world_body.R() * query.T_world_body.R().transpose()) * 180 / M_PI;
  return lc;
}

std::size_t LoopCloser::databaseBytes() const {
  std::size_t n = 0;
  for (const Stored& s : database_)
    n += sizeof(Stored) + s.descriptors.size() * (sizeof(Descriptor) + sizeof(Eigen::Vector3f));
  return n;
}

void LoopCloser::finish() {
  if (unsolved_) solve_ms_ += graph_.optimize();
  unsolved_ = false;
  since_solve_ = 0;
}

Pose LoopCloser::correctionAt(Timestamp t) const {
  const int i = graph_.nodeAtOrBefore(t);
  if (i < 0) return Pose::identity();
  if (i + 1 >= graph_.size()) return graph_.correction(i);
  const double a = toSeconds(t - graph_.time(i)) / toSeconds(graph_.time(i + 1) - graph_.time(i));
  return interpolate(graph_.correction(i), graph_.correction(i + 1), a);
}

}  // namespace mcvio
