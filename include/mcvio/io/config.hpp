#pragma once
// The mcvio configuration: cameras, IMU, and one options block per module, read from and
// written to one YAML file (documented key by key in docs/config.md). Unknown keys, missing
// keys and wrong types are errors that name the file, the key and the line.
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "mcvio/camera/camera_model.hpp"
#include "mcvio/core/geometry.hpp"
#include "mcvio/estimator/options.hpp"
#include "mcvio/frontend/options.hpp"
#include "mcvio/loop/options.hpp"

namespace mcvio {

struct CameraConfig {
  std::string name;                  ///< "cam0"
  CameraModelType model = CameraModelType::PinholeRadtan;
  std::vector<double> intrinsics;    ///< model order, see camera_model.hpp
  std::vector<double> distortion;
  int width = 0, height = 0;
  double rate_hz = 0.0;              ///< 0 = unknown
  Pose T_body_cam;                   ///< camera pose in the body (IMU) frame
  double time_offset_s = 0.0;        ///< t_imu = t_cam + time_offset_s (Kalibr's timeshift_cam_imu)
  double fov_deg = 0.0;              ///< the lens's field of view (image circle); 0 = the model's whole domain
  std::string mask;                  ///< optional mask image (non-zero = usable), relative to the config
  std::string topic;                 ///< ROS topic, optional
  std::string folder;                ///< dataset folder under mav0/, default = name

  /// Builds the camera model; throws mcvio::Error naming the camera on bad parameters.
  CameraModelPtr makeModel() const;
};

struct ImuConfig {
  double rate_hz = 200.0;
  double gyro_noise_density = 0.0;   ///< rad/s/sqrt(Hz)
  double gyro_random_walk = 0.0;     ///< rad/s^2/sqrt(Hz)
  double accel_noise_density = 0.0;  ///< m/s^2/sqrt(Hz)
  double accel_random_walk = 0.0;    ///< m/s^3/sqrt(Hz)
  double gravity_magnitude = 9.81;   ///< m/s^2
  /// A sample with an axis beyond these is a glitch, not motion: dropped with a warning. Above
  /// the full scale of common MEMS IMUs (+-24 g, +-2000 deg/s); raise them for a sensor with more.
  double accel_range = 300.0;  ///< m/s^2, per axis
  double gyro_range = 40.0;    ///< rad/s, per axis
  std::string topic;

  /// Why the sample is not a measurement ("a_x = 1e+09 m/s^2 beyond imu.accelerometer_range
  /// 300"), or empty if it is one (finite and in range).
  std::string implausible(const Vec3& gyro, const Vec3& accel) const;
};

struct Config {
  std::vector<CameraConfig> cameras;
  ImuConfig imu;
  FrontendOptions frontend;
  EstimatorOptions estimator;
  InitializerOptions initializer;
  LoopOptions loop;
  std::string source;  ///< where it was read from (for messages)

  /// Checks values (counts, signs, ranges); throws mcvio::Error naming the key.
  void validate() const;
};

/// Reads an mcvio YAML file (strict: unknown keys are errors).
Config loadConfig(const std::filesystem::path& path);
/// Parses mcvio YAML text; `source` names it in error messages.
Config parseConfig(const std::string& text, const std::string& source);
/// The config with keys set from "key.path=value" strings (`--set`), each value YAML ("12",
/// "fast", "[1, 0.5]"), as if the file had said so: read as strictly (an unknown key or a wrong
/// type is an error naming the setting), then validated with all of them applied. Lists are
/// indexed: "cameras[1].time_offset_s=0.002". `source` stays the config's.
Config withSettings(const Config& config, const std::vector<std::string>& settings);
/// Writes a config that loadConfig() reads back to the same values. Option blocks list only
/// the keys that differ from the defaults unless `all_options`.
void saveConfig(const Config& config, const std::filesystem::path& path, bool all_options = false);
std::string configToYaml(const Config& config, bool all_options = false);

}  // namespace mcvio
