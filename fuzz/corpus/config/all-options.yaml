# mcvio configuration; keys are documented in docs/config.md
mcvio_config_version: 1
cameras:
  - name: front
    model: kannala-brandt
    intrinsics: [220, 220, 408, 343]
    distortion: [0.01, -0.0040000000000000001, 0.00080000000000000004, -0.0001]
    resolution: [816, 686]
    rate_hz: 24.5
    T_body_cam:
      - [0, 0, 1, 0.10000000000000001]
      - [-1, 0, 0, 0]
      - [0, -1, 0, 0.10000000000000001]
      - [0, 0, 0, 1]
    time_offset_s: 0
    fov_deg: 190
    folder: front
  - name: back
    model: kannala-brandt
    intrinsics: [221, 220.5, 407, 344]
    distortion: [0.010999999999999999, -0.0044999999999999997, 0.00089999999999999998, -0.0001]
    resolution: [816, 686]
    rate_hz: 24.5
    T_body_cam:
      - [0, 4.4408920985006262e-16, -1, -0.10000000000000001]
      - [1, 0, 0, 0]
      - [0, -1, -4.4408920985006262e-16, 0.10000000000000001]
      - [0, 0, 0, 1]
    time_offset_s: 0
    fov_deg: 190
    folder: back
imu:
  rate_hz: 200
  gyroscope_noise_density: 0.00016967999999999999
  gyroscope_random_walk: 1.9392999999999999e-05
  accelerometer_noise_density: 0.002
  accelerometer_random_walk: 0.0030000000000000001
  gravity_magnitude: 9.8100000000000005
frontend:
  backend: cpu
  profile: accurate
  max_features: 150
  min_distance_px: 30
  pyramid_levels: 3
  lk_window: 15
  lk_affine_iterations: 0
  lk_max_iterations: 30
  anchor_refinement: true
  anchor_window: 21
  anchor_max_shift_px: 1.5
  anchor_huber_scale: 2
  anchor_min_ncc: 0.5
  lk_epsilon_px: 0.01
  fb_threshold_px: 1
  fb_level: 0
  ransac_threshold_px: 1
  harris_block_size: 3
  harris_k: 0.040000000000000001
  harris_quality: 2.0000000000000002e-05
  nms_radius_px: 2
  detection_level: 1
  gyro_prediction: true
  use_model_mask: true
  detection_margin_px: 30
  groundtruth_noise_px: 0.5
  groundtruth_noise_correlation: 0
estimator:
  window_size: 10
  keyframe_parallax_px: 10
  max_keyframe_interval_s: 0.5
  imu_noise_from_data: true
  keyframe_min_tracked: 20
  cauchy_scale_px: 1
  pixel_noise_px: 1
  camera_weights: true
  estimate_extrinsics: false
  estimate_time_offset: false
  max_iterations: 3
  function_tolerance: 0.01
  settle_error_px: 1
  max_solver_time_s: 0.040000000000000001
  num_threads: 1
  max_landmarks_per_camera: 0
  min_depth_m: 0.10000000000000001
  max_depth_m: 100
  min_triangulation_parallax_px: 2
  outlier_threshold_px: 3
  max_accel_bias: 2.5
  max_gyro_bias: 1
  max_position_jump_m: 1
  max_rotation_jump_deg: 20
  min_tracked_landmarks: 10
  max_blind_time_s: 3
  max_imu_gap_s: 0.050000000000000003
  max_imu_bridge_s: 0.5
  max_outlier_share: 0.25
initializer:
  min_tracked_features: 30
  min_parallax_px: 20
  max_gravity_error: 0.5
  max_scale_uncertainty: 0.059999999999999998
  rig_scale: true
  ground_height_m: 0
  allow_static_start: true
  static_max_gyro_std: 0.14999999999999999
  static_max_accel_std: 1.5
  min_window_frames: 10
  min_window_span_s: 1
  static_max_gyro_bias: 0.20000000000000001
  static_window_s: 1
  static_max_pixel_motion: 1
