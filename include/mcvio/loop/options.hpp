#pragma once
// Loop closure's options (the config's `loop:` block, docs/config.md). Dependency-free so that
// the config can hold them.
namespace mcvio {

struct LoopOptions {
  bool enable = true;
  double min_gap_s = 15.0;            ///< a keyframe is matched against keyframes at least this much older
  double search_radius_m = 2.0;       ///< candidates within this of the keyframe's (corrected) position ...
  double search_radius_per_m = 0.05;  ///< ... plus this per metre travelled since the candidate (the odometry's drift)
  int candidates = 3;                 ///< the nearest candidates tried per keyframe
  int max_descriptor_distance = 64;   ///< bits of 256: a match's Hamming distance at most
  double match_ratio = 0.8;           ///< best distance below this times the second best
  int min_inliers = 25;               ///< points the place's pose must explain
  double inlier_angle_deg = 0.3;      ///< a bearing within this of its point is an inlier
  int optimize_every = 10;            ///< keyframes from a pose-graph solve to the next, when loops came in since
  double odometry_sigma_per_m =
      0.02;  ///< pose graph: an odometry edge's position sigma per metre it spans (5 mm at least)
  double odometry_sigma_yaw_deg_per_m = 0.1;  ///< ... its heading's, per metre (0.01 deg at least)
  double loop_sigma_m = 0.01;  ///< pose graph: added to a loop edge's measured sigmas (in every direction)
  double loop_sigma_yaw_deg = 0.05;
};

}  // namespace mcvio
