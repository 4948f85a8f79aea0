%YAML:1.0
---
model_type: MEI
camera_name: cam2
image_width: 1280
image_height: 1024
mirror_parameters:
   xi: 1.2
distortion_parameters:
   k1: -0.2
   k2: 0.05
   p1: 0.001
   p2: -0.0005
projection_parameters:
   gamma1: 600.0
   gamma2: 600.0
   u0: 640.0
   v0: 512.0
