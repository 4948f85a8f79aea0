#pragma once
// The multi-camera front-end: one tracker per camera, cameras processed in parallel, each
// given the rotation its camera made since its previous image (integrated from the gyro).
#include <deque>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "mcvio/core/sensor.hpp"
#include "mcvio/core/thread_pool.hpp"
#include "mcvio/frontend/tracker.hpp"
#include "mcvio/io/config.hpp"

namespace mcvio {

struct FrontendFrame {
  Timestamp t = 0;
  std::vector<CameraFeatures> cameras;  ///< one entry per camera present in the frame
};

class Frontend {
 public:
  /// `cameras`: indices into config.cameras (empty = all). `backend` overrides
  /// config.frontend.backend when not empty; `auto` picks cuda when usable, else cpu;
  /// `cpu:fast` (or `cuda:` / `auto:` with `accurate` or `fast`) also sets the profile.
  /// `threads` = cameras processed at once (0 = one per camera, at most the core count).
  /// `dataset` is needed by the `groundtruth` backend (a simulated dataset folder).
  Frontend(const Config& config, std::vector<int> cameras, const std::string& backend = "", int threads = 0,
           const std::filesystem::path& dataset = {});

  /// Adds IMU samples (in time order); they give the gyro rotation between images.
  void addImu(const ImuSample& s);
  /// The estimator's gyro bias: from now on rotations are bias-corrected and also serve the
  /// outlier test (before, only the prediction of where features go).
  void setGyroBias(const Vec3& bias);
  /// Tracks every camera image of the frame. Decodes the images (not timed). An image equal
  /// to its camera's previous one byte for byte (a stalled driver repeating its last frame; a
  /// real sensor's noise never repeats) is left out of the frame, with a warning, as if it had
  /// not come: tracked, its zero motion would tell the estimator the rig stands still.
  FrontendFrame process(const MultiCameraFrame& frame);
  /// Images left out so far as repeats of their camera's previous one.
  std::size_t repeatedImages() const { return repeated_images_; }

  const std::string& backend() const { return backend_; }
  /// The cpu / cuda trackers' profile (frontend.profile, or the one `backend` named); empty
  /// for the backends that have none (opencv, groundtruth).
  std::string profile() const { return backend_ == "cpu" || backend_ == "cuda" ? config_.frontend.profile : std::string(); }
  const std::vector<int>& cameras() const { return cameras_; }

 private:
  std::optional<Mat3> cameraRotation(std::size_t slot, Timestamp t) const;
  Config config_;
  std::vector<int> cameras_;
  std::string backend_;
  std::vector<std::unique_ptr<CameraTracker>> trackers_;
  std::vector<Timestamp> last_t_;
  std::vector<ImageU8Ptr> last_image_;  ///< per slot, for the repeat test
  std::size_t repeated_images_ = 0;
  std::deque<ImuSample> imu_;
  std::optional<Vec3> gyro_bias_;
  std::unique_ptr<ThreadPool> pool_;
};

/// Rotation of the body at t1 in the body frame at t0, from gyro samples (piecewise
/// constant between samples, midpoint of neighbours); nullopt if the samples do not cover
/// [t0, t1].
std::optional<Mat3> integrateGyro(const std::deque<ImuSample>& imu, Timestamp t0, Timestamp t1,
                                  const Vec3& bias = Vec3::Zero());

}  // namespace mcvio
