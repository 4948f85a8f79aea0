T_BS:
  cols: 4
  rows: 4
  data: [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]
rate_hz: 20
resolution: [16, 12]
camera_model: pinhole
intrinsics: [15, 15, 8, 6]
distortion_model: equidistant
distortion_coefficients: [0.01, 0, 0, 0]
