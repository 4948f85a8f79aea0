name: mono
description: One forward pinhole-radtan camera (EuRoC cam0) on the euroc-like figure-eight flight.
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
  rate_hz: 200
  gyroscope_noise_density: 1.6968e-04
  gyroscope_random_walk: 1.9393e-05
  accelerometer_noise_density: 2.0e-3
  accelerometer_random_walk: 3.0e-3
cameras:
  - name: cam0
    model: pinhole-radtan
    intrinsics: [458.654, 457.296, 367.215, 248.375]
    distortion: [-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05]
    resolution: [752, 480]
    rate_hz: 20
    T_body_cam: [[0, 0, 1, 0.05], [-1, 0, 0, 0.0], [0, -1, 0, 0.0], [0, 0, 0, 1]]
