name: euroc-v101-real-imu
description: >
  The real EuRoC V1_01_easy IMU and its ground truth (from ../shared/data or $MCVIO_DATA),
  with EuRoC's cam0/cam1 rendered along the real trajectory in a room fitted around it.
duration_s: 60
seed: 5
scene:
  type: room
  size: [8, 8, 3.5]
  fit_to_trajectory: true
  margin: 1.2
  boxes: 6
trajectory:
  type: replay
  file: data:euroc/V1_01_micro/mav0/state_groundtruth_estimate0/data.csv
  knot_spacing_s: 0.05
imu:
  source: real
  file: data:euroc/V1_01_micro/mav0/imu0/data.csv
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
    T_body_cam: [[0.0148655429818, -0.999880929698, 0.00414029679422, -0.0216401454975],
                 [0.999557249008, 0.0149672133247, 0.025715529948, -0.064676986768],
                 [-0.0257744366974, 0.00375618835797, 0.999660727178, 0.00981073058949],
                 [0, 0, 0, 1]]
  - name: cam1
    model: pinhole-radtan
    intrinsics: [457.587, 456.134, 379.999, 255.238]
    distortion: [-0.28368365, 0.07451284, -0.00010473, -3.55590700e-05]
    resolution: [752, 480]
    rate_hz: 20
    T_body_cam: [[0.0125552670891, -0.999755099723, 0.0182237714554, -0.0198435579556],
                 [0.999598781151, 0.0130119051815, 0.0251588363115, 0.0453689425024],
                 [-0.0253898008918, 0.0179005838253, 0.999517347078, 0.00786212447038],
                 [0, 0, 0, 1]]
