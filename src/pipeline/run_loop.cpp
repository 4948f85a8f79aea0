#include "run_loop.hpp"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <limits>

#include "mcvio/core/error.hpp"
#include "mcvio/estimator/camera_rig.hpp"

namespace mcvio {
RunLoopClosure::RunLoopClosure(const Config& cfg, const std::vector<int>& cameras)
    : cameras_(cameras),
      T_body_cam_(CameraRig::fromConfig(cfg, cameras).T_body_cam),
      closer_(cfg.loop, T_body_cam_),
      queue_(1 << 16) {
  for (int c : cameras) models_.push_back(cfg.cameras.at(static_cast<std::size_t>(c)).makeModel());
  thread_ = std::thread([this] {
    while (auto kf = queue_.pop()) {
      if (!failed_) take(*kf);
      {
        std::lock_guard lock(live_mutex_);
        ++processed_;
      }
      live_cv_.notify_all();
    }
  });
}

void RunLoopClosure::take(const LoopKeyframe& kf) {
  try {
    if (const auto lc = closer_.add(kf))
      spdlog::debug("loop: keyframe t={} recognises t={} ({} matches, {} inliers, {:.3f} m, {:.2f} deg)",
                    formatSeconds(lc->t), formatSeconds(lc->t_match), lc->matches, lc->inliers, lc->shift_m,
                    lc->turn_deg);
    const Pose newest = closer_.graph().correction(closer_.graph().size() - 1);
    std::lock_guard lock(live_mutex_);
    live_ = {newest, closer_.closures().size()};
  } catch (const std::exception& e) {
    // The odometry goes on; the corrected trajectory is what the graph had until here.
    spdlog::warn("loop closure stopped at keyframe t={}: {}", formatSeconds(kf.t), e.what());
    failed_ = true;
  }
}

RunLoopClosure::~RunLoopClosure() {
  queue_.close();
  if (thread_.joinable()) thread_.join();
}

void RunLoopClosure::keyframeMade(const FrontendFrame& frame, const MultiCameraFrame& images, const NavState& state) {
  Pending p{state.t, {}};
  for (const auto& cf : frame.cameras) {
    const auto it = std::find(cameras_.begin(), cameras_.end(), cf.camera);
    if (it == cameras_.end()) continue;
    const auto slot = static_cast<std::size_t>(it - cameras_.begin());
    // The frame's image of this camera (a dataset's frames hold a slot per camera, a live
    // program's its images in any order).
    const auto im = std::find_if(images.images.begin(), images.images.end(),
                                 [&](const std::optional<CameraImage>& c) { return c && c->camera == cf.camera; });
    if (im == images.images.end()) continue;
    ImageU8Ptr image;
    try {
      image = (*im)->image.get();
    } catch (const Error&) {
      continue;  // the front-end reported it
    }
    // Gravity in the camera, and where it goes in the image from each feature.
    const Vec3 g_cam = (state.T_world_body.q() * T_body_cam_[slot].q()).inverse() * Vec3(0, 0, -1);
    const CameraModel& model = *models_[slot];
    for (const auto& f : cf.features) {
      Vec2 down(0, 1);
      const auto a = model.project(f.bearing);
      const auto b = model.project(f.bearing + 0.05 * g_cam);
      if (a && b && (*b - *a).norm() > 1e-3) down = (*b - *a).normalized();
      const auto d = describe(*image, f.pixel, down);
      if (!d) continue;
      LoopKeyframe::Point pt;
      pt.slot = static_cast<int>(slot);
      pt.bearing = f.bearing;
      pt.descriptor = *d;
      p.points.emplace_back(f.id, pt);
    }
  }
  pending_[state.t] = std::move(p);
}

void RunLoopClosure::pointsFinalized(const std::vector<MapPoint>& points, Timestamp t) {
  for (const auto& m : points) positions_[m.id] = {m.p_world, t};
}

void RunLoopClosure::keyframesFinalized(const std::vector<NavState>& keyframes,
                                        const std::vector<MapPoint>& window_points) {
  std::unordered_map<std::uint64_t, Vec3> window;
  for (const auto& m : window_points) window[m.id] = m.p_world;
  for (const auto& k : keyframes) {
    const auto it = pending_.find(k.t);
    if (it == pending_.end()) continue;  // made before a reset, or without images
    LoopKeyframe kf;
    kf.t = k.t;
    kf.T_world_body = k.T_world_body;
    for (auto& [id, pt] : it->second.points) {
      auto pos = positions_.find(id);
      if (pos != positions_.end()) {
        pt.has_position = true;
        pt.p_world = pos->second.p;
      } else if (const auto w = window.find(id); w != window.end()) {
        pt.has_position = true;
        pt.p_world = w->second;
      }
      kf.points.push_back(pt);
    }
    // Keyframes made before this one and never finalised were dropped with a reset.
    pending_.erase(pending_.begin(), std::next(it));
    ++submitted_;
    queue_.push(std::move(kf));
  }
  // A landmark finalised before the oldest waiting keyframe was made is seen by none of them
  // (a feature tracked on after its landmark left the window gets a landmark anew).
  if (!pending_.empty()) {
    const Timestamp oldest = pending_.begin()->first;
    std::erase_if(positions_, [&](const auto& e) { return e.second.finalized < oldest; });
  }
}

void RunLoopClosure::frameDone(const EstimatorFrameResult& r, const FrontendFrame& features,
                               const MultiCameraFrame& images, const std::vector<MapPoint>& new_points,
                               const std::vector<NavState>& new_keyframes) {
  if (r.keyframe && r.initialized && r.failure.empty()) keyframeMade(features, images, r.state);
  pointsFinalized(new_points, r.t);
  keyframesFinalized(new_keyframes);
}

void RunLoopClosure::finish(const std::vector<MapPoint>& new_points, const std::vector<NavState>& new_keyframes,
                            const std::vector<NavState>& window_keyframes, const std::vector<MapPoint>& window_points) {
  if (finished_) return;
  pointsFinalized(new_points, std::numeric_limits<Timestamp>::max());
  keyframesFinalized(new_keyframes);
  keyframesFinalized(window_keyframes, window_points);
  queue_.close();
  if (thread_.joinable()) thread_.join();
  if (!failed_) {
    try {
      closer_.finish();
    } catch (const std::exception& e) {
      spdlog::warn("loop closure's last solve failed: {}", e.what());
    }
  }
  finished_ = true;
}

void RunLoopClosure::drain() {
  std::unique_lock lock(live_mutex_);
  live_cv_.wait(lock, [&] { return processed_ >= submitted_; });
}

RunLoopClosure::Live RunLoopClosure::live() const {
  std::lock_guard lock(live_mutex_);
  return live_;
}

Trajectory RunLoopClosure::corrected(const Trajectory& odometry) const {
  Trajectory out;
  out.reserve(odometry.size());
  for (const auto& s : odometry) out.push_back({s.t, closer_.correctionAt(s.t) * s.pose});
  return out;
}

}  // namespace mcvio
