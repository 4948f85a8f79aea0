#include "mcvio/pipeline/odometry.hpp"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <limits>

#include "mcvio/core/error.hpp"
#include "mcvio/estimator/initialization/initializer.hpp"
#include "run_loop.hpp"

namespace mcvio {

void Odometry::checkCamera(int camera, const char* where) const {
  if (camera < 0 || static_cast<std::size_t>(camera) >= config_.cameras.size())
    throw Error(where, fmt::format("camera {} is not in the config ({} cameras)", camera, config_.cameras.size()));
}

Odometry::Odometry(const Config& config, OdometryOptions options) : config_(config) {
  for (int c : options.cameras) checkCamera(c, "OdometryOptions::cameras");
  // The front-end takes an empty list as every camera; the estimator gets the list it made.
  frontend_ = std::make_unique<Frontend>(config_, options.cameras, options.frontend, options.frontend_threads);
  const std::vector<int>& cameras = frontend_->cameras();
  Config est = config_;
  if (options.replay) est.estimator = offlineOptions(est.estimator);
  estimator_ = std::make_unique<Estimator>(est, cameras);
  estimator_->setInitSource(makeBuiltinInitSource(config_, cameras));
  if (config_.loop.enable) loop_ = std::make_unique<RunLoopClosure>(config_, cameras);
}

Odometry::~Odometry() = default;

Pose Odometry::loopCorrection() const {
  return loop_ ? loop_->live().correction : Pose::identity();
}
std::size_t Odometry::loopClosures() const {
  return loop_ ? loop_->live().closures : 0;
}

void Odometry::onFrame(std::function<void(const EstimatorFrameResult&)> callback) {
  on_frame_ = std::move(callback);
}

std::optional<ImuRateState> Odometry::addImu(const ImuSample& sample) {
  // The estimator drops (and reports) a sample that does not increase; the front-end, whose
  // gyro integration assumes increasing stamps, must not see it either.
  if (last_imu_t_ && sample.t <= *last_imu_t_) return estimator_->addImu(sample);
  last_imu_t_ = sample.t;
  frontend_->addImu(sample);
  std::optional<ImuRateState> out = estimator_->addImu(sample);
  // As `mcvio run`: a frame is tracked once the IMU reaches it, after that sample.
  processPending(sample.t);
  return out;
}

void Odometry::addImages(std::vector<OdometryImage> images) {
  MultiCameraFrame frame;
  frame.t = std::numeric_limits<Timestamp>::max();
  for (auto& im : images) {
    checkCamera(im.camera, "Odometry::addImages");
    const auto& cam = config_.cameras[static_cast<std::size_t>(im.camera)];
    CameraImage ci;
    ci.camera = im.camera;
    ci.t = im.t + fromSeconds(cam.time_offset_s);
    ci.image =
        LazyImage::fromImage(std::move(im.image), fmt::format("{} image at t={}", cam.name, formatSeconds(im.t)));
    frame.t = std::min(frame.t, ci.t);
    frame.images.emplace_back(std::move(ci));
  }
  if (frame.images.empty()) return;
  addFrame(std::move(frame));
}

void Odometry::addFrame(MultiCameraFrame frame) {
  if (frame.count() == 0) return;
  // The trackers step from a camera's previous image: an older frame would be tracked
  // backwards in time, and the estimator would drop it anyway.
  if (last_frame_t_ && frame.t <= *last_frame_t_) {
    ++dropped_frames_;
    spdlog::warn("odometry: frame at t={} is not after the previous one (t={}); dropped ({} so far)",
                 formatSeconds(frame.t), formatSeconds(*last_frame_t_), dropped_frames_);
    return;
  }
  last_frame_t_ = frame.t;
  if (pending_.empty() && last_imu_t_ && *last_imu_t_ >= frame.t) {
    process(frame);
    return;
  }
  pending_.push_back(std::move(frame));
}

void Odometry::flush() {
  processPending(std::numeric_limits<Timestamp>::max());
  if (loop_) loop_->drain();
}

void Odometry::processPending(Timestamp up_to) {
  while (!pending_.empty() && pending_.front().t <= up_to) {
    const MultiCameraFrame frame = std::move(pending_.front());
    pending_.pop_front();
    process(frame);
  }
}

void Odometry::process(const MultiCameraFrame& frame) {
  const FrontendFrame features = frontend_->process(frame);
  const EstimatorFrameResult r = estimator_->addFrame(features);
  std::vector<MapPoint> points = estimator_->takeFinalizedPoints();
  std::vector<NavState> keyframes = estimator_->takeFinalizedKeyframes();
  if (loop_) loop_->frameDone(r, features, frame, points, keyframes);
  for (const auto& im : frame.images)
    if (im) im->image.release();
  finalized_points_.insert(finalized_points_.end(), points.begin(), points.end());
  finalized_keyframes_.insert(finalized_keyframes_.end(), keyframes.begin(), keyframes.end());
  // The next frame's gyro prediction uses the bias just estimated (no lag: one thread).
  if (const auto bg = estimator_->gyroBias()) frontend_->setGyroBias(*bg);
  if (on_frame_) on_frame_(r);
}

bool Odometry::initialized() const {
  return estimator_->initialized();
}
std::vector<NavState> Odometry::takeFinalizedKeyframes() {
  return std::exchange(finalized_keyframes_, {});
}
std::vector<MapPoint> Odometry::takeFinalizedPoints() {
  return std::exchange(finalized_points_, {});
}
std::vector<NavState> Odometry::windowKeyframes() const {
  return estimator_->windowKeyframes();
}
std::vector<MapPoint> Odometry::windowPoints() const {
  return estimator_->windowPoints();
}
const std::string& Odometry::frontendBackend() const {
  return frontend_->backend();
}

}  // namespace mcvio
