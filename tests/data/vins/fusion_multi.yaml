%YAML:1.0
# VINS-Fusion / MCVIO style: cameras in their own camodocal files beside this config.
imu: 1
num_of_cam: 3
imu_topic: "/imu0"
image0_topic: "/cam0/image_raw"
image1_topic: "/cam1/image_raw"
image2_topic: "/cam2/image_raw"
cam0_calib: "cam0_pinhole.yaml"
cam1_calib: "cam1_kb.yaml"
cam2_calib: "cam2_mei.yaml"
image_width: 752
image_height: 480
body_T_cam0: !!opencv-matrix
   rows: 4
   cols: 4
   dt: d
   data: [0.0148655429818, -0.999880929698, 0.00414029679422, -0.0216401454975,
           0.999557249008, 0.0149672133247, 0.025715529948, -0.064676986768,
          -0.0257744366974, 0.00375618835797, 0.999660727178, 0.00981073058949,
           0, 0, 0, 1]
body_T_cam1: !!opencv-matrix
   rows: 4
   cols: 4
   dt: d
   data: [-1, 0, 0, 0.0,
           0, -1, 0, 0.1,
           0, 0, 1, 0.0,
           0, 0, 0, 1]
body_T_cam2: !!opencv-matrix
   rows: 4
   cols: 4
   dt: d
   data: [0, 0, 1, 0.05,
          1, 0, 0, 0.0,
          0, 1, 0, 0.0,
          0, 0, 0, 1]
acc_n: 0.1
gyr_n: 0.01
acc_w: 0.001
gyr_w: 0.0001
g_norm: 9.805
td: 0.002
