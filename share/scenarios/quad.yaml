name: quad
description: Four 90-degree pinhole cameras facing front, left, back and right on a ground robot in a machine hall.
duration_s: 60
seed: 4
scene:
  type: hall
  size: [30, 20, 8]
  fit_to_trajectory: true
  margin: 4.0
  boxes: 18
  texel_m: 0.008
trajectory:
  type: ground-robot
  center: [0, 0, 0.4]
  size: [6.0, 4.0, 0.0]
  corner_radius: 1.5
  speed: 0.8
imu:
  rate_hz: 200
  gyroscope_noise_density: 1.6968e-04
  gyroscope_random_walk: 1.9393e-05
  accelerometer_noise_density: 2.0e-3
  accelerometer_random_walk: 3.0e-3
cameras:
  - name: front
    model: pinhole-radtan
    intrinsics: [320, 320, 319.5, 239.5]
    distortion: [-0.05, 0.01, 0, 0]
    resolution: [640, 480]
    rate_hz: 20
    T_body_cam: [[0, 0, 1, 0.15], [-1, 0, 0, 0.0], [0, -1, 0, 0.2], [0, 0, 0, 1]]
  - name: left
    model: pinhole-radtan
    intrinsics: [320, 320, 319.5, 239.5]
    distortion: [-0.05, 0.01, 0, 0]
    resolution: [640, 480]
    rate_hz: 20
    T_body_cam: [[1, 0, 0, 0.0], [0, 0, 1, 0.15], [0, -1, 0, 0.2], [0, 0, 0, 1]]
  - name: back
    model: pinhole-radtan
    intrinsics: [320, 320, 319.5, 239.5]
    distortion: [-0.05, 0.01, 0, 0]
    resolution: [640, 480]
    rate_hz: 20
    T_body_cam: [[0, 0, -1, -0.15], [1, 0, 0, 0.0], [0, -1, 0, 0.2], [0, 0, 0, 1]]
  - name: right
    model: pinhole-radtan
    intrinsics: [320, 320, 319.5, 239.5]
    distortion: [-0.05, 0.01, 0, 0]
    resolution: [640, 480]
    rate_hz: 20
    T_body_cam: [[-1, 0, 0, 0.0], [0, 0, -1, -0.15], [0, -1, 0, 0.2], [0, 0, 0, 1]]
