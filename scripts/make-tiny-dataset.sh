#!/usr/bin/env bash
# Writes a minimal two-camera EuRoC folder (calibration, IMU at rest, no images) to $1 and
# prints its path; used by demo.sh when no real data is at hand.
set -euo pipefail
root=$1
mkdir -p "$root/mav0/imu0" "$root/mav0/cam0/data" "$root/mav0/cam1/data"
cat > "$root/mav0/imu0/sensor.yaml" <<'YAML'
rate_hz: 200
gyroscope_noise_density: 1.6968e-04
gyroscope_random_walk: 1.9393e-05
accelerometer_noise_density: 2.0e-3
accelerometer_random_walk: 3.0e-3
YAML
for k in 0 1; do
  cat > "$root/mav0/cam$k/sensor.yaml" <<YAML
T_BS:
  cols: 4
  rows: 4
  data: [0, -1, 0, 0, 1, 0, 0, $( [ $k = 0 ] && echo -0.05 || echo 0.05 ), 0, 0, 1, 0, 0, 0, 0, 1]
rate_hz: 20
resolution: [752, 480]
camera_model: pinhole
intrinsics: [458.654, 457.296, 367.215, 248.375]
distortion_model: radial-tangential
distortion_coefficients: [-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05]
YAML
  echo "#timestamp [ns],filename" > "$root/mav0/cam$k/data.csv"
done
{
  echo "#timestamp [ns],w_x,w_y,w_z,a_x,a_y,a_z"
  for i in $(seq 0 199); do echo "$((1000000000 + i * 5000000)),0,0,0,0,0,9.81"; done
} > "$root/mav0/imu0/data.csv"
echo "$root"
