name: helmet-fisheye
description: >
  The paper's helmet rig: two fisheye cameras (Kannala-Brandt, 190-degree lenses: the image
  circle ends 95 degrees off the axis, cut by the sensor's top and bottom edges, black
  beyond) facing front and back, 816x686 at 24.5 Hz, IMU at 200 Hz, carried on a walk through a room and down a
  corridor and back.
duration_s: 60
seed: 2
scene:
  type: room-corridor
  center: [0, 0, 0]
  size: [8, 8, 3.0]
  fit_to_trajectory: false
  boxes: 6
trajectory:
  type: handheld
  center: [5.0, 0, 1.7]
  size: [8.0, 0.6, 0.05]
  corner_radius: 0.55
  speed: 1.0
imu:
  rate_hz: 200
  gyroscope_noise_density: 1.6968e-04
  gyroscope_random_walk: 1.9393e-05
  accelerometer_noise_density: 2.0e-3
  accelerometer_random_walk: 3.0e-3
cameras:
  - name: front
    model: kannala-brandt
    intrinsics: [220.0, 220.0, 408.0, 343.0]
    distortion: [0.01, -0.004, 0.0008, -0.0001]
    resolution: [816, 686]
    fov_deg: 190
    rate_hz: 24.5
    T_body_cam: [[0, 0, 1, 0.10], [-1, 0, 0, 0.0], [0, -1, 0, 0.10], [0, 0, 0, 1]]
  - name: back
    model: kannala-brandt
    intrinsics: [221.0, 220.5, 407.0, 344.0]
    distortion: [0.011, -0.0045, 0.0009, -0.0001]
    resolution: [816, 686]
    fov_deg: 190
    rate_hz: 24.5
    T_body_cam: [[0, 0, -1, -0.10], [1, 0, 0, 0.0], [0, -1, 0, 0.10], [0, 0, 0, 1]]
rendering:
  noise_std: 2.5
  vignetting: 0.35
  exposure_variation: 0.1
