#pragma once
// The cameras a back-end component works with, as slots: config indices, focal lengths and
// extrinsics in slot order, and the state time of a frame. Shared
// by the estimator, the initializer and the initialisation experiment.
#include <algorithm>
#include <limits>
#include <vector>

#include "mcvio/frontend/frontend.hpp"
#include "mcvio/io/config.hpp"

namespace mcvio {

struct CameraRig {
  std::vector<int> cameras;          ///< config indices, in slot order
  std::vector<double> focal;         ///< per slot, pixels
  std::vector<Pose> T_body_cam;      ///< per slot

  /// `cameras` empty = all of the config's.
  static CameraRig fromConfig(const Config& config, std::vector<int> cameras) {
    CameraRig r;
    if (cameras.empty())
      for (std::size_t i = 0; i < config.cameras.size(); ++i) cameras.push_back(static_cast<int>(i));
    r.cameras = std::move(cameras);
    for (int c : r.cameras) {
      const CameraConfig& cc = config.cameras.at(static_cast<std::size_t>(c));
      r.focal.push_back(cc.makeModel()->focalLength());
      r.T_body_cam.push_back(cc.T_body_cam);
    }
    return r;
  }

  /// Slot of a config camera index, or -1.
  int slotOf(int camera) const {
    const auto it = std::find(cameras.begin(), cameras.end(), camera);
    return it == cameras.end() ? -1 : static_cast<int>(it - cameras.begin());
  }

  /// A frame's state time: its earliest image of these cameras. Image stamps are on the IMU
  /// clock already (the dataset reader adds each camera's time_offset_s once).
  Timestamp stateTime(const FrontendFrame& frame) const {
    Timestamp t = std::numeric_limits<Timestamp>::max();
    for (const auto& cf : frame.cameras)
      if (slotOf(cf.camera) >= 0) t = std::min(t, cf.t);
    return t == std::numeric_limits<Timestamp>::max() ? frame.t : t;
  }
};

}  // namespace mcvio
