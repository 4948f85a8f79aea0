#pragma once
// Front-end options (the `frontend:` block of the config). Plain data, no dependencies, so
// the front-end core can include it. Defaults are VINS-Mono's where the paper keeps them.
#include <string>

namespace mcvio {

struct FrontendOptions {
  std::string backend = "cpu";      ///< cpu | opencv | cuda | auto | groundtruth
  int max_features = 150;           ///< feature budget per camera
  int min_distance_px = 30;         ///< between a new corner and any existing track
  int pyramid_levels = 3;           ///< LK pyramid levels above the base image
  int lk_window = 21;               ///< LK window side in pixels (odd)
  int lk_max_iterations = 30;
  double lk_epsilon_px = 0.01;      ///< LK stops when an update is shorter than this
  double fb_threshold_px = 1.0;     ///< forward-backward check; <= 0 disables it
  double ransac_threshold_px = 1.0; ///< essential-matrix RANSAC, on bearings at focal length
  int harris_block_size = 3;        ///< structure-tensor window
  double harris_k = 0.04;
  double harris_quality = 0.01;     ///< response threshold relative to the frame's strongest corner
  int nms_radius_px = 2;            ///< non-maximum suppression radius
  bool gyro_prediction = true;      ///< start LK from the IMU-rotated position
  bool use_model_mask = true;       ///< mask the model's invalid region (fisheye border)
};

}  // namespace mcvio
