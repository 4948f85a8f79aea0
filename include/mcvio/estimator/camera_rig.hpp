#pragma once
// The cameras a back-end component works with, as slots: config indices, focal lengths,
// extrinsics and configured time offsets in slot order, and the state time of a frame. Shared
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
  std::vector<double> time_offset;   ///< per slot: t_imu = t_cam + offset [s]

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
      r.time_offset.push_back(cc.time_offset_s);
    }
    return r;
  }

  /// Slot of a config camera index, or -1.
  int slotOf(int camera) const {
    const auto it = std::find(cameras.begin(), cameras.end(), camera);
    return it == cameras.end() ? -1 : static_cast<int>(it - cameras.begin());
  }

  /// A frame's state time on the IMU clock: its earliest image of these cameras, offset.
  Timestamp stateTime(const FrontendFrame& frame) const {
    Timestamp t = std::numeric_limits<Timestamp>::max();
    for (const auto& cf : frame.cameras) {
      const int slot = slotOf(cf.camera);
      if (slot >= 0) t = std::min(t, cf.t + fromSeconds(time_offset[static_cast<std::size_t>(slot)]));
    }
    return t == std::numeric_limits<Timestamp>::max() ? frame.t : t;
  }
};

}  // namespace mcvio
