// The `groundtruth` backend, for simulated datasets: the true feature tracks. Each frame the
// simulator's map points are projected through the ground-truth pose and the camera model;
// a point is visible where the range image agrees with its distance (2%), so occluded points
// are not seen. Tracks keep their id while visible; new ones are spread by the quad-tree up
// to the budget, 30 px apart; every pixel gets Gaussian noise of `groundtruth_noise_px`,
// white or, with `groundtruth_noise_correlation` rho > 0, a first-order autoregressive
// process along each track (e_k = rho e_(k-1) + sqrt(1 - rho^2) sigma n_k: the same sigma per
// pixel, errors that persist over ~1/(1 - rho) frames, as a real tracker's drift does).
// It lets front-end and back-end errors be told apart.
#include <random>
#include <unordered_map>

#include "mcvio/core/error.hpp"
#include "mcvio/frontend/quadtree.hpp"
#include "mcvio/io/image_io.hpp"
#include "mcvio/io/point_cloud_io.hpp"
#include "mcvio/io/trajectory_io.hpp"
#include "tracker_common.hpp"

namespace mcvio {

namespace {

class GroundTruthTracker final : public CameraTracker {
 public:
  GroundTruthTracker(TrackerSetup setup, std::filesystem::path depth_dir, std::shared_ptr<const PointCloud> map,
                     std::shared_ptr<const std::vector<GroundTruthState>> truth, Pose T_body_cam)
      : setup_(std::move(setup)), depth_dir_(std::move(depth_dir)), map_(std::move(map)), truth_(std::move(truth)),
        T_body_cam_(T_body_cam), rng_(static_cast<std::uint64_t>(setup_.camera) * 7919 + 1) {}

  std::string_view backend() const override { return "groundtruth"; }

  CameraFeatures track(const ImageU8&, Timestamp t, const std::optional<Mat3>&, bool) override {
    const frontend_detail::TrackTimer timer;
    const CameraModel& cam = *setup_.model;
    const auto& o = setup_.options;
    CameraFeatures out;
    out.camera = setup_.camera;
    out.t = t;
    const auto T_wb = poseAt(*truth_, t);
    if (!T_wb) throw Error(atTime("groundtruth", t), "no ground truth at this image time");
    const Pose T_cw = (*T_wb * T_body_cam_).inverse();
    int w = 0, h = 0;
    const fs_path depth = depth_dir_ / (std::to_string(t) + ".png");
    const auto range = readPng16(depth, w, h);
    std::normal_distribution<double> noise(0.0, o.groundtruth_noise_px);
    // Visible map points and where they are.
    std::unordered_map<std::size_t, Vec2> visible;
    for (std::size_t i = 0; i < map_->points.size(); ++i) {
      const Vec3 x = T_cw * map_->points[i];
      const auto px = cam.project(x);
      if (!px || !cam.inImage(*px, 2.0)) continue;
      const int u = static_cast<int>(std::lround(px->x())), v = static_cast<int>(std::lround(px->y()));
      const double r = range[static_cast<std::size_t>(v) * w + u] * 1e-3;
      if (r <= 0 || std::abs(r - x.norm()) > 0.02 * x.norm()) continue;  // occluded
      visible.emplace(i, *px);
    }
    const double dt = have_prev_ ? toSeconds(t - prev_t_) : 0.0;
    const double rho = o.groundtruth_noise_correlation, fresh = std::sqrt(1.0 - rho * rho);
    std::vector<Feature> next;
    std::unordered_map<std::uint64_t, Vec2> next_error;
    for (const auto& f : features_) {
      const std::size_t idx = point_of_.at(f.id);
      const auto it = visible.find(idx);
      if (it == visible.end()) continue;
      const Vec2 e = rho * error_.at(f.id) + fresh * Vec2(noise(rng_), noise(rng_));
      const Vec2 px = it->second + e;
      if (!cam.inImage(px, 1.0)) continue;
      const auto b = cam.unproject(px);
      if (!b) continue;
      next.push_back(frontend_detail::advanced(f, px, *b, dt));
      next_error.emplace(f.id, e);
    }
    frontend_detail::thinByDistance(next, o.min_distance_px, cam.width(), cam.height());
    // The surviving tracks' map points and errors only: ended ones are forgotten (a long run
    // would otherwise keep them all).
    std::unordered_map<std::uint64_t, std::size_t> kept_point;
    std::unordered_map<std::uint64_t, Vec2> kept_error;
    for (const auto& f : next) {
      kept_point.emplace(f.id, point_of_.at(f.id));
      kept_error.emplace(f.id, next_error.at(f.id));
    }
    features_ = next;
    point_of_ = std::move(kept_point);
    error_ = std::move(kept_error);
    // New tracks: visible points away from existing ones, spread by the quad-tree.
    const int wanted = o.max_features - static_cast<int>(features_.size());
    if (wanted > 0) {
      frontend_detail::DistanceGrid grid(o.min_distance_px, cam.width(), cam.height());
      for (const auto& f : features_) grid.add(f.pixel);
      std::vector<fe::Corner> cands;
      std::vector<std::size_t> cand_point;
      for (const auto& [idx, px] : visible) {
        if (grid.near(px)) continue;
        // Deterministic pseudo-random score, so the quad-tree's pick per node is unbiased.
        const float score = static_cast<float>((idx * 2654435761u) % 1000003u);
        cands.push_back({static_cast<float>(px.x()), static_cast<float>(px.y()), score});
        cand_point.push_back(idx);
      }
      for (std::size_t k : fe::quadTreeSelect(cands, static_cast<std::size_t>(wanted), cam.width(), cam.height())) {
        const Vec2 e(noise(rng_), noise(rng_));
        const Vec2 px = Vec2(cands[k].x, cands[k].y) + e;
        if (grid.near(px) || !cam.inImage(px, 1.0)) continue;
        if (!frontend_detail::addNewFeature(features_, out, *setup_.ids, cam, px)) continue;
        point_of_[features_.back().id] = cand_point[k];
        error_[features_.back().id] = e;
        grid.add(px);
      }
    }
    have_prev_ = true;
    prev_t_ = t;
    out.features = features_;
    timer.stamp(out);
    return out;
  }

 private:
  using fs_path = std::filesystem::path;
  TrackerSetup setup_;
  fs_path depth_dir_;
  std::shared_ptr<const PointCloud> map_;
  std::shared_ptr<const std::vector<GroundTruthState>> truth_;
  Pose T_body_cam_;
  std::mt19937_64 rng_;
  std::vector<Feature> features_;
  std::unordered_map<std::uint64_t, std::size_t> point_of_;  // feature id -> map point
  std::unordered_map<std::uint64_t, Vec2> error_;            // feature id -> its current pixel noise
  bool have_prev_ = false;
  Timestamp prev_t_ = 0;
};

}  // namespace

std::unique_ptr<CameraTracker> makeGroundTruthTracker(TrackerSetup setup, const std::filesystem::path& depth_dir,
                                                      std::shared_ptr<const PointCloud> map,
                                                      std::shared_ptr<const std::vector<GroundTruthState>> truth,
                                                      const Pose& T_body_cam) {
  if (!std::filesystem::is_directory(depth_dir))
    throw Error(depth_dir.string(), "the groundtruth front-end needs the simulator's range images (simulate without --no-depth)");
  return std::make_unique<GroundTruthTracker>(std::move(setup), depth_dir, std::move(map), std::move(truth), T_body_cam);
}

}  // namespace mcvio
