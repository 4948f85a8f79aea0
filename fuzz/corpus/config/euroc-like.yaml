# mcvio configuration; keys are documented in docs/config.md
mcvio_config_version: 1
cameras:
  - name: cam0
    model: pinhole-radtan
    intrinsics: [458.654, 457.29599999999999, 367.21499999999997, 248.375]
    distortion: [-0.28340810999999999, 0.073959070000000002, 0.00019358999999999999, 1.7618711400000001e-05]
    resolution: [752, 480]
    rate_hz: 20
    T_body_cam:
      - [0, 0, 1, 0.050000000000000003]
      - [-1, 0, 0, 0.055]
      - [0, -1, 0, 0]
      - [0, 0, 0, 1]
    time_offset_s: 0
    folder: cam0
  - name: cam1
    model: pinhole-radtan
    intrinsics: [457.58699999999999, 456.13400000000001, 379.99900000000002, 255.238]
    distortion: [-0.28368365000000001, 0.074512839999999997, -0.00010473, -3.5559070000000001e-05]
    resolution: [752, 480]
    rate_hz: 20
    T_body_cam:
      - [0, 0, 1, 0.050000000000000003]
      - [-1, 0, 0, -0.055]
      - [0, -1, 0, 0]
      - [0, 0, 0, 1]
    time_offset_s: 0
    folder: cam1
imu:
  rate_hz: 200
  gyroscope_noise_density: 0.00016967999999999999
  gyroscope_random_walk: 1.9392999999999999e-05
  accelerometer_noise_density: 0.002
  accelerometer_random_walk: 0.0030000000000000001
  gravity_magnitude: 9.8100000000000005
