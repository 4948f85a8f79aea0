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
      - [0, 3.3306690738754696e-16, -1, -0.10000000000000001]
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
