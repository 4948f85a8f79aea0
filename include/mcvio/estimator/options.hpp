#pragma once
// Back-end options (the `estimator:` and `initializer:` blocks of the config).
#include <algorithm>

namespace mcvio {

struct EstimatorOptions {
  int window_size = 10;                 ///< keyframes in the sliding window (plus the newest frame)
  double keyframe_parallax_px = 10.0;   ///< rotation-compensated parallax for a new keyframe (the largest camera mean)
  int keyframe_min_tracked = 20;        ///< fewer tracked features than this forces a keyframe
  /// A frame this long after the last keyframe is a keyframe whatever its parallax (0: no
  /// limit). Bounds a stand's or a slow motion's IMU interval (docs/estimator.md).
  double max_keyframe_interval_s = 0.5;
  /// The preintegration's white-noise densities raised to what the IMU's samples show, where
  /// that is 1.5 times the configured ones or more (ImuNoiseMeter: a drone's rotors).
  bool imu_noise_from_data = true;
  double cauchy_scale_px = 1.0;         ///< Cauchy loss scale, in pixels at the focal length
  double pixel_noise_px = 1.0;          ///< reprojection standard deviation [px at the focal length]; 1.0, not
                                        ///< VINS's 1.5: better ATE on euroc-like and helmet (docs/benchmarks.md)
  bool camera_weights = true;           ///< the paper's alpha_i = (N_i / N_max)^2
  bool estimate_extrinsics = false;
  bool estimate_time_offset = false;
  int max_iterations = 3;               ///< measured: 3-8 give the same ATE on euroc-like and helmet-fisheye (docs/benchmarks.md)
  double function_tolerance = 1e-2;     ///< stop when a step changes the cost by less (relative); 1e-2 vs Ceres' 1e-6:
                                        ///< same ATE, 1.7 instead of 4 evaluations per solve (docs/benchmarks.md)
  /// A warm-started solve that leaves the newest frame's landmarks (with depth) a median
  /// reprojection error above this [px at the focal length] solves on to convergence (Ceres'
  /// 1e-6): the 1 % tolerance is relative to the whole window's cost, in which one frame's
  /// misfit under the robust loss hardly shows (docs/estimator.md).
  double settle_error_px = 1.0;
  double max_solver_time_s = 0.04;
  int num_threads = 1;
  // Landmarks.
  double min_depth_m = 0.1;             ///< triangulated points closer than this are rejected
  double max_depth_m = 100.0;
  double min_triangulation_parallax_px = 2.0;  ///< ray angle at the focal length
  double outlier_threshold_px = 3.0;    ///< reprojection error that removes a landmark
  int max_landmarks_per_camera = 0;     ///< in one solve, the most-observed first (0 = all)
  // Failure detection (a failure resets the estimator, which then re-initialises).
  double max_accel_bias = 2.5;          ///< |b_a| [m/s^2]
  double max_gyro_bias = 1.0;           ///< |b_g| [rad/s]
  double max_position_jump_m = 1.0;     ///< correction of the newest position beyond its IMU prediction
  double max_rotation_jump_deg = 20.0;  ///< same, rotation
  int min_tracked_landmarks = 10;       ///< per camera; fewer in every camera counts as blind
  double max_blind_time_s = 3.0;        ///< IMU-only time (all cameras blind) before a reset
  double max_imu_gap_s = 0.05;          ///< a longer gap between IMU samples is a gap: bridged on vision or reset
  /// The longest IMU gap the cameras carry: its frames' intervals carry the unknown motion's
  /// noise and vision sets their motion, where one camera has min_tracked_landmarks landmarks
  /// (with depth) in every frame of it. A longer gap, or one with too few landmarks, resets.
  /// At most max_imu_gap_s: every gap resets.
  double max_imu_bridge_s = 0.5;
  /// The longest IMU gap that does not reset, and the key that sets it: the bridge, unless it
  /// is no longer than max_imu_gap_s (then every gap resets).
  double longestCarriedImuGap() const { return std::max(max_imu_gap_s, max_imu_bridge_s); }
  const char* longestCarriedImuGapKey() const { return max_imu_bridge_s > max_imu_gap_s ? "max_imu_bridge_s" : "max_imu_gap_s"; }
  /// Share of the newest frames' landmarks (with depth) that the outlier test rejects, pooled
  /// over the last 5 frames, beyond which vision and the IMU disagree: the state went wrong
  /// (an IMU glitch within the sensor's range) and vision is being thrown away. Measured: at
  /// most 0.075 in one frame of a normal run (opencv tracks), 0.15-0.7 a frame after such a glitch.
  double max_outlier_share = 0.25;
};

/// The options for an offline run (`mcvio run` without --realtime, init-rate, bench backend):
/// no solver time budget, so a run gives the same result on any machine and under any load.
/// The budget is a real-time safeguard.
inline EstimatorOptions offlineOptions(EstimatorOptions o) {
  o.max_solver_time_s = 1e9;
  return o;
}

struct InitializerOptions {
  int min_tracked_features = 30;        ///< "stable tracking" for principal-camera selection
  double min_parallax_px = 20.0;        ///< at the principal camera's focal length
  double max_gravity_error = 0.5;       ///< |g| must be within this of the configured magnitude [m/s^2]
  double max_scale_uncertainty = 0.06;  ///< relative standard deviation of the aligned scale above which an attempt waits (0.06: docs/benchmarks.md)
  double accel_bias_sigma = 0.2;        ///< [m/s^2] the accelerometer bias's prior std in the alignment; 0: taken as 0
  bool rig_scale = true;                ///< also measure the scale from the other cameras' lever arms (rig_scale.hpp) and fuse it
  double ground_height_m = 0;           ///< a ground robot's body above its flat floor [m]: scale from the floor; 0 = unknown
  bool allow_static_start = true;       ///< initialise from the accelerometer when at rest
  double static_max_gyro_std = 0.15;    ///< [rad/s] over the window, for a static start (EuRoC V1_01 rotors: 0.09)
  double static_max_accel_std = 1.5;    ///< [m/s^2] (EuRoC V1_01 standing, rotors on: up to 1.2); the images decide
  double static_max_gyro_bias = 0.2;    ///< [rad/s] a larger mean rate is a turn, not a bias
  int min_window_frames = 10;           ///< window frames before a visual-inertial attempt (short windows mistake acceleration for gravity)
  double min_window_span_s = 1.0;      ///< time the aligned frames must span: scale comes from accelerations
  /// The same where the IMU's samples show 1.5 times the configured accelerometer noise or
  /// more (ImuNoiseMeter: a drone's rotors), whose integrations need a longer window.
  double min_window_span_vibrating_s = 2.5;
  double static_window_s = 1.0;         ///< how long the rig must have been at rest
  double static_max_pixel_motion = 1.0; ///< mean rotation-compensated image motion over that time [px]
};

}  // namespace mcvio
