#include "mcvio/frontend/frontend.hpp"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <thread>

#include "mcvio/core/error.hpp"
#include "mcvio/frontend/engine.hpp"
#include "mcvio/io/euroc_reader.hpp"
#include "mcvio/io/image_io.hpp"
#include "mcvio/io/point_cloud_io.hpp"
#include "mcvio/io/trajectory_io.hpp"

namespace mcvio {

std::optional<Mat3> integrateGyro(const std::deque<ImuSample>& imu, Timestamp t0, Timestamp t1, const Vec3& bias) {
  if (imu.empty() || t1 < t0 || imu.front().t > t0 || imu.back().t < t1) return std::nullopt;
  Mat3 R = Mat3::Identity();
  for (std::size_t i = 0; i + 1 < imu.size(); ++i) {
    const Timestamp a = std::max(imu[i].t, t0), b = std::min(imu[i + 1].t, t1);
    if (b <= a) continue;
    // Mean rate of the interval's two samples (midpoint rule).
    const Vec3 w = 0.5 * (imu[i].gyro + imu[i + 1].gyro) - bias;
    R = R * so3::exp(w * toSeconds(b - a));
  }
  return R;
}

std::unique_ptr<CameraTracker> makeGroundTruthTracker(TrackerSetup setup, const std::filesystem::path& depth_dir,
                                                      std::shared_ptr<const PointCloud> map,
                                                      std::shared_ptr<const std::vector<GroundTruthState>> truth,
                                                      const Pose& T_body_cam);

Frontend::Frontend(const Config& config, std::vector<int> cameras, const std::string& backend, int threads,
                   const std::filesystem::path& dataset)
    : config_(config), cameras_(std::move(cameras)) {
  if (cameras_.empty())
    for (int i = 0; i < static_cast<int>(config.cameras.size()); ++i) cameras_.push_back(i);
  backend_ = backend.empty() ? config.frontend.backend : backend;
  // "cpu:fast": a backend with a profile of the tracker's options (applyFrontendProfile).
  if (const auto colon = backend_.find(':'); colon != std::string::npos) {
    const std::string entry = backend_, profile = entry.substr(colon + 1);
    backend_ = entry.substr(0, colon);
    if (backend_ != "cpu" && backend_ != "cuda" && backend_ != "auto")
      throw Error("--frontend", "'" + entry + "': profiles are the cpu and cuda trackers' (cpu:fast, cuda:accurate)");
    if (!applyFrontendProfile(config_.frontend, profile))
      throw Error("--frontend", "'" + entry + "': the profile must be accurate or fast");
  }
  // The CUDA engine's LK is translational only; the affine refinement of the window is the
  // cpu engine's.
  const bool cuda_can = config_.frontend.lk_affine_iterations == 0;
  if (backend_ == "cuda" && !cuda_can)
    throw Error("frontend.lk_affine_iterations", "the cuda backend has no affine LK refinement: set it to 0, or use --frontend cpu");
  if (backend_ == "auto") {
    std::string why;
    if (!cuda_can) {
      spdlog::info("frontend: frontend.lk_affine_iterations is the cpu backend's; using the cpu backend");
      backend_ = "cpu";
    } else if (fe::cudaEngineAvailable(&why)) {
      backend_ = "cuda";
    } else {
      spdlog::info("frontend: cuda backend unavailable ({}); using the cpu backend", why);
      backend_ = "cpu";
    }
  }
  auto ids = std::make_shared<FeatureIdSource>();
  // The groundtruth backend reads the simulator's map and ground truth once for all cameras.
  std::shared_ptr<const PointCloud> map;
  std::shared_ptr<const std::vector<GroundTruthState>> truth;
  std::filesystem::path mav0;
  if (backend_ == "groundtruth") {
    if (dataset.empty()) throw Error("--frontend groundtruth", "needs the simulated dataset folder");
    mav0 = std::filesystem::exists(dataset / "mav0") ? dataset / "mav0" : dataset;
    const auto map_file = mav0.parent_path() / "map.ply";
    const auto gt_file = mav0 / "state_groundtruth_estimate0" / "data.csv";
    if (!std::filesystem::exists(map_file) || !std::filesystem::exists(gt_file))
      throw Error(dataset.string(), "the groundtruth front-end needs a simulated dataset (map.ply and ground truth)");
    map = std::make_shared<const PointCloud>(readPly(map_file));
    truth = std::make_shared<const std::vector<GroundTruthState>>(readEurocGroundTruth(gt_file));
  }
  const std::filesystem::path base = std::filesystem::path(config.source).parent_path();
  for (int c : cameras_) {
    if (c < 0 || c >= static_cast<int>(config.cameras.size()))
      throw Error("--cameras", "camera " + std::to_string(c) + " does not exist (the config has " +
                                   std::to_string(config.cameras.size()) + ")");
    const CameraConfig& cc = config.cameras[static_cast<std::size_t>(c)];
    TrackerSetup s;
    s.camera = c;
    s.model = cc.makeModel();
    s.options = config_.frontend;
    s.ids = ids;
    if (!cc.mask.empty()) {
      const ImageU8 m = readImageGray(std::filesystem::path(cc.mask).is_relative() ? base / cc.mask : std::filesystem::path(cc.mask));
      if (m.width != cc.width || m.height != cc.height)
        throw Error(cc.mask, "mask is " + std::to_string(m.width) + "x" + std::to_string(m.height) + ", camera '" + cc.name +
                                 "' is " + std::to_string(cc.width) + "x" + std::to_string(cc.height));
      s.mask = m.pixels;
    }
    if (backend_ == "groundtruth")
      trackers_.push_back(makeGroundTruthTracker(std::move(s), mav0 / cc.folder / "depth", map, truth, cc.T_body_cam));
    else
      trackers_.push_back(makeCameraTracker(backend_, std::move(s)));
  }
  last_t_.assign(cameras_.size(), 0);
  last_image_.resize(cameras_.size());
  const std::size_t hw = std::max(1u, std::thread::hardware_concurrency());
  const std::size_t n = threads > 0 ? static_cast<std::size_t>(threads) : std::min(hw, cameras_.size());
  pool_ = std::make_unique<ThreadPool>(n);
}

void Frontend::addImu(const ImuSample& s) {
  if (!imu_.empty() && s.t <= imu_.back().t)
    throw Error(atTime("imu", s.t), "IMU sample is not after the previous one (" + formatSeconds(imu_.back().t) + " s)");
  // A glitch would turn the gyro prediction of every track in its interval; the neighbours
  // interpolate across it (the estimator, fed the same samples, says so).
  if (!config_.imu.implausible(s.gyro, s.accel).empty()) return;
  imu_.push_back(s);
}

void Frontend::setGyroBias(const Vec3& bias) { gyro_bias_ = bias; }

std::optional<Mat3> Frontend::cameraRotation(std::size_t slot, Timestamp t) const {
  if (last_t_[slot] == 0) return std::nullopt;
  const auto R_body = integrateGyro(imu_, last_t_[slot], t, gyro_bias_.value_or(Vec3::Zero()));
  if (!R_body) return std::nullopt;
  const Mat3 R_bc = config_.cameras[static_cast<std::size_t>(cameras_[slot])].T_body_cam.R();
  return R_bc.transpose() * *R_body * R_bc;
}

FrontendFrame Frontend::process(const MultiCameraFrame& frame) {
  FrontendFrame out;
  out.t = frame.t;
  // The frame's images, decoded before the clocks start.
  struct Job {
    std::size_t slot;
    ImageU8Ptr image;
    Timestamp t;
  };
  std::vector<Job> jobs;
  for (const auto& im : frame.images) {
    if (!im) continue;
    const auto it = std::find(cameras_.begin(), cameras_.end(), im->camera);
    if (it == cameras_.end()) continue;
    // A camera image that cannot be decoded (truncated file) or is not the calibrated size is
    // skipped with its name; the other cameras of the frame still count.
    const auto slot = static_cast<std::size_t>(it - cameras_.begin());
    ImageU8Ptr image;
    try {
      image = decodeCalibratedImage(*im, config_.cameras[static_cast<std::size_t>(im->camera)]);
    } catch (const Error& e) {
      spdlog::warn("{}; image skipped", e.what());
      continue;
    }
    // A repeat costs a full compare; a new image differs within its first bytes.
    const ImageU8Ptr& last = last_image_[slot];
    if (last && (last == image || (last->width == image->width && last->height == image->height &&
                                   std::equal(last->pixels.begin(), last->pixels.end(), image->pixels.begin())))) {
      if (++repeated_images_ <= 5 || repeated_images_ % 100 == 0)
        spdlog::warn("{} at t={}: the same image as the camera's previous one (a stalled driver, or black frames); left "
                     "out ({} so far)",
                     im->image.source(), formatSeconds(im->t), repeated_images_);
      continue;
    }
    last_image_[slot] = image;
    jobs.push_back({slot, std::move(image), im->t});
  }
  std::vector<CameraFeatures> results(jobs.size());
  pool_->parallelFor(jobs.size(), [&](std::size_t i) {
    const Job& j = jobs[i];
    const auto R = cameraRotation(j.slot, j.t);
    results[i] = trackers_[j.slot]->track(*j.image, j.t, R, gyro_bias_.has_value());
    results[i].gyro_rotation = R.has_value();
  });
  for (std::size_t i = 0; i < jobs.size(); ++i) {
    last_t_[jobs[i].slot] = jobs[i].t;
    out.cameras.push_back(std::move(results[i]));
  }
  // Keep only the IMU samples some camera still needs.
  Timestamp oldest = frame.t;
  for (Timestamp t : last_t_)
    if (t > 0) oldest = std::min(oldest, t);
  while (imu_.size() > 2 && imu_[1].t <= oldest) imu_.pop_front();
  return out;
}

}  // namespace mcvio
