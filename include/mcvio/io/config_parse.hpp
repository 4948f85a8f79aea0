#pragma once
// Parsing of the config's building blocks, for other YAML files that embed them (the
// simulator's scenarios list cameras and an IMU exactly as the config does).
#include "mcvio/io/config.hpp"
#include "mcvio/io/yaml_node.hpp"

namespace mcvio {

/// One entry of `cameras:` (strict: finish() is called).
CameraConfig parseCameraConfig(yaml::Map m, std::size_t index);
/// Reads the IMU keys of the config's `imu:` block from `m` (the caller calls finish(), so
/// that it may read keys of its own from the same map first).
void parseImuConfig(yaml::Map& m, ImuConfig& out);

}  // namespace mcvio
