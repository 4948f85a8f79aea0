name: corridor
description: >
  Two cameras walked down a long corridor whose walls are uniform for long stretches: the
  side camera (cam0, facing the left wall) often sees almost nothing trackable, the forward
  camera (cam1) sees the floor and the far end. A single side camera should often fail to
  initialise here, as in the paper's Corridor sequence.
duration_s: 60
seed: 3
scene:
  type: corridor
  center: [0, 0, 0]
  size: [40, 2.4, 3.0]
  fit_to_trajectory: false
  textureless_fraction: 0.7
trajectory:
  type: handheld
  center: [20, 0, 1.5]
  size: [18.0, 0.45, 0.05]
  corner_radius: 0.4
  speed: 1.0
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
    # Facing left (body +y).
    T_body_cam: [[1, 0, 0, 0.0], [0, 0, 1, 0.06], [0, -1, 0, 0.0], [0, 0, 0, 1]]
  - name: cam1
    model: pinhole-radtan
    intrinsics: [457.587, 456.134, 379.999, 255.238]
    distortion: [-0.28368365, 0.07451284, -0.00010473, -3.55590700e-05]
    resolution: [752, 480]
    rate_hz: 20
    T_body_cam: [[0, 0, 1, 0.06], [-1, 0, 0, 0.0], [0, -1, 0, 0.0], [0, 0, 0, 1]]
