# mcvio configuration; keys are documented in docs/config.md
mcvio_config_version: 1
cameras:
  - name: cam0
    model: pinhole-radtan
    intrinsics: [458.654, 457.29599999999999, 367.21499999999997, 248.375]
    distortion: [-0.28340810999999999, 0.073959070000000002, 0.00019358999999999999, 1.7618711400000001e-05]
    resolution: [752, 480]
    rate_hz: 0
    T_body_cam:
      - [0.014865542981798097, -0.99988092969828768, 0.004140296794221926, -0.021640145497499999]
      - [0.99955724900817311, 0.014967213324710515, 0.025715529947982999, -0.064676986768000003]
      - [-0.025774436697420133, 0.0037561883579683708, 0.99966072717795118, 0.0098107305894900004]
      - [0, 0, 0, 1]
    time_offset_s: 0.002
    topic: /cam0/image_raw
    folder: cam0
  - name: cam1
    model: kannala-brandt
    intrinsics: [190.97847715128717, 190.97330705212261, 254.93170605935475, 256.8974428996504]
    distortion: [0.0034823894022493434, 0.0007150348452162257, -0.0020532361418706202, 0.00020293673591811182]
    resolution: [512, 512]
    rate_hz: 0
    T_body_cam:
      - [-1, 0, 0, 0]
      - [0, -1, 0, 0.10000000000000001]
      - [0, 0, 1, 0]
      - [0, 0, 0, 1]
    time_offset_s: 0.002
    topic: /cam1/image_raw
    folder: cam1
  - name: cam2
    model: mei
    intrinsics: [1.2, 600, 600, 640, 512]
    distortion: [-0.20000000000000001, 0.050000000000000003, 0.001, -0.00050000000000000001]
    resolution: [1280, 1024]
    rate_hz: 0
    T_body_cam:
      - [0, 3.3306690738754696e-16, 1, 0.050000000000000003]
      - [1, 0, 0, 0]
      - [0, 1, -4.4408920985006262e-16, 0]
      - [0, 0, 0, 1]
    time_offset_s: 0.002
    topic: /cam2/image_raw
    folder: cam2
imu:
  rate_hz: 200
  gyroscope_noise_density: 0.01
  gyroscope_random_walk: 0.0001
  accelerometer_noise_density: 0.10000000000000001
  accelerometer_random_walk: 0.001
  gravity_magnitude: 9.8049999999999997
  topic: /imu0
