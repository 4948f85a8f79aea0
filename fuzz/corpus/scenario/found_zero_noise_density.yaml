name: euroc-like
description: >
  Two forward c, 11 cm
  baseline) on a drone flying a figure-eight in a Vicon-room-sized room with furniture.
duration_s: 60
seed: 1
scene:
  type: room
  size: [8, 8, 3.5]
  fit_to_trajectory: true
  boxes: 8
trajectory:
  type: figure-eight
  center: [0, 0, 1.4]
  size: [2.5, 1.6, 0.3]
  speed: 1.2
imu:
  rate_hz: 201
  gyroscope_noise_density: 1.6968e-04
  gyroscope_random_walk: 1.9393e-05
  accelerometer_noise_density: 0.0e-3
  accelerometer_random_walk: 3.0e-3
cameras:
  - name: cam0
    model: pinhole-radtan
    intrinsics: [458.654, 457.296, 367.215, 248.375]
    distortion: [-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05]
    resolution: [752, 480]
    rate_hz: 20
    # Body frame: x forward, y left, z up. Camera: z forward, x right, y down.
    T_body_cam: [[0, 0, 1, 0.05], [-1, 0, 0, 0.055], [0, -1, 0, 0.0], [0, 0, 0, 1]]
  - name: cam1
    model: pinhole-radtan
    intrinsics: [457.587, 456.134, 379.999, 255.238]
    distortion: [-0.28368365, 0.07451284, -0.00010473, -3.55590700e-05]
    resolution: [752, 480]
    rate_hz: 20
    T_body_cam: [[0, 0, 1, 0.05], [-1, 0, 0, -0.055], [0, -1, 0, 0.0], [0, 0, 0, 1]]
rendering:
  noise_std: 2.0
  vignetting: 0.25
  exposure_variation: 0.1
  motion_blur_samples: 1
output:
  depth: true
  map_density: 40
