#pragma once
// Sensor samples as they travel from a source (dataset reader, simulator, ROS) to the pipeline.
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <variant>
#include <vector>

#include "mcvio/core/geometry.hpp"
#include "mcvio/core/image.hpp"
#include "mcvio/core/time.hpp"

namespace mcvio {

/// One IMU reading in the IMU (body) frame: angular rate [rad/s] and specific force [m/s^2].
struct ImuSample {
  Timestamp t = 0;
  Vec3 gyro = Vec3::Zero();
  Vec3 accel = Vec3::Zero();
};

/// An image that is decoded on first use and then cached; safe to share between threads.
class LazyImage {
 public:
  using Loader = std::function<ImageU8()>;
  LazyImage() = default;
  LazyImage(std::string source, Loader loader)
      : state_(std::make_shared<State>()) {
    state_->source = std::move(source);
    state_->loader = std::move(loader);
  }
  static LazyImage fromImage(ImageU8 image, std::string source = "memory");

  /// Decodes the image if needed; throws mcvio::Error naming the source if it cannot.
  ImageU8Ptr get() const;
  const std::string& source() const;
  bool valid() const { return static_cast<bool>(state_); }
  /// Frees the decoded pixels (the loader stays, so get() decodes again).
  void release() const;

 private:
  struct State {
    std::string source;
    Loader loader;
    std::mutex mutex;
    ImageU8Ptr image;
  };
  std::shared_ptr<State> state_;
};

/// One camera's image at one instant.
struct CameraImage {
  int camera = 0;      ///< index into the config's camera list
  Timestamp t = 0;     ///< the image's timestamp on the IMU clock (t_cam + the camera's time_offset_s)
  LazyImage image;
};

/// Images of all cameras taken at (nearly) the same instant; a camera may be absent.
struct MultiCameraFrame {
  Timestamp t = 0;                                 ///< reference time (the earliest image)
  std::vector<std::optional<CameraImage>> images;  ///< one slot per camera
  int count() const {
    int n = 0;
    for (const auto& im : images) n += im.has_value();
    return n;
  }
};

/// Full ground-truth state of the body, as in EuRoC's state_groundtruth_estimate0.
struct GroundTruthState {
  Timestamp t = 0;
  Pose T_world_body;
  Vec3 v_world = Vec3::Zero();
  Vec3 bias_gyro = Vec3::Zero();
  Vec3 bias_accel = Vec3::Zero();
};

using SensorEvent = std::variant<ImuSample, MultiCameraFrame>;

inline Timestamp eventTime(const SensorEvent& e) {
  return std::visit([](const auto& v) { return v.t; }, e);
}

}  // namespace mcvio
