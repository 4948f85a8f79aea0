#pragma once
// Per-camera feature trackers behind one interface, and what they output. A tracker steps
// frame to frame: it tracks its features into the new image, rejects outliers, and tops the
// set up with new corners. Backends: `cpu` (mcvio's own, no OpenCV inside), `opencv`
// (VINS-Mono's tracker rebuilt on OpenCV calls, the baseline every speed claim is measured
// against), `cuda` (the GPU backend, when built and a device is usable).
#include <array>
#include <atomic>
#include <cstdint>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "mcvio/camera/camera_model.hpp"
#include "mcvio/core/image.hpp"
#include "mcvio/core/time.hpp"
#include "mcvio/frontend/options.hpp"

namespace mcvio {
namespace fe {
class TrackerEngine;
}

struct Feature {
  std::uint64_t id = 0;      ///< unique over all cameras of a run
  Vec2 pixel = Vec2::Zero();
  Vec3 bearing = Vec3::Zero();   ///< unit vector in the camera frame (undistorted)
  Vec2 velocity = Vec2::Zero();  ///< pixel velocity [px/s] since the previous frame
  int track_length = 1;          ///< frames this feature has been seen in, this one included
};

struct CameraFeatures {
  int camera = 0;
  Timestamp t = 0;
  std::vector<Feature> features;
  int new_features = 0;
  double wall_ms = 0, cpu_ms = 0;  ///< time spent in track() (thread CPU clock)
  /// Of wall_ms, the part spent in the image engine's calls (cpu / cuda backends; < 0 for
  /// the others): the rest is the tracker's decisions, which run on the host either way.
  double engine_wall_ms = -1;
  /// Whether the frame came with the gyro's rotation since this camera's previous frame (set
  /// by Frontend): without it LK starts from the old pixels and RANSAC fits an essential
  /// matrix. Missing on a first frame, or where the IMU did not reach the image's time.
  bool gyro_rotation = false;
};

/// Hands out feature ids, unique over all the cameras that share it and the same in every
/// run: camera c's k-th feature (k = 1, 2, ...) gets k * kMaxCameras + c. One counter for all
/// cameras would number features in whatever order the camera threads happened to run, and
/// the back-end (its landmarks are keyed by id, and sums run in that order) would differ from
/// run to run.
class FeatureIdSource {
 public:
  static constexpr int kMaxCameras = 64;
  std::uint64_t next(int camera) {
    if (camera < 0 || camera >= kMaxCameras)
      throw std::out_of_range("feature ids: camera index " + std::to_string(camera) + " is not below " + std::to_string(kMaxCameras));
    const std::uint64_t k = next_[static_cast<std::size_t>(camera)].fetch_add(1, std::memory_order_relaxed) + 1;
    return k * kMaxCameras + static_cast<std::uint64_t>(camera);
  }

 private:
  std::array<std::atomic<std::uint64_t>, kMaxCameras> next_{};
};

class CameraTracker {
 public:
  virtual ~CameraTracker() = default;
  virtual std::string_view backend() const = 0;
  /// Processes the next image. `R_prev_curr`, if known (gyro), is the rotation of this
  /// camera's frame now in its frame at the previous image: it predicts where features go.
  /// Only when `rotation_accurate` (integrated with a calibrated gyro bias) is it also used as
  /// the rotation of the outlier test: a raw gyro's bias (0.08 rad/s on EuRoC's z axis, 2 px
  /// per frame) would otherwise reject good tracks near the image border.
  virtual CameraFeatures track(const ImageU8& image, Timestamp t, const std::optional<Mat3>& R_prev_curr,
                               bool rotation_accurate = false) = 0;
};

struct TrackerSetup {
  int camera = 0;
  CameraModelPtr model;
  FrontendOptions options;
  std::shared_ptr<FeatureIdSource> ids;
  std::vector<std::uint8_t> mask;  ///< width*height, non-zero = usable; empty = whole image
};

/// `cpu`, `opencv` or `cuda` (where built and a device is usable); throws mcvio::Error for an
/// unknown name or an unusable device.
std::unique_ptr<CameraTracker> makeCameraTracker(const std::string& backend, TrackerSetup setup);
/// The `cpu`/`cuda` tracker around a given image engine (the tests hand it the CUDA engine run
/// by the CPU emulator).
std::unique_ptr<CameraTracker> makeEngineTracker(TrackerSetup setup, std::unique_ptr<fe::TrackerEngine> engine);

/// Thread CPU time in milliseconds (CLOCK_THREAD_CPUTIME_ID).
double threadCpuMs();
/// Monotonic wall time in milliseconds.
double wallMs();

}  // namespace mcvio
