#pragma once
// Built-in motions and the replay of real trajectories, all as PoseSplines. Built-in motions
// use a forward-left-up body frame (x forward, z up).
#include <filesystem>
#include <string>

#include "mcvio/sim/spline.hpp"

namespace mcvio::sim {

struct TrajectorySpec {
  std::string type = "figure-eight";  ///< figure-eight | handheld | ground-robot | replay
  Vec3 center = Vec3(0, 0, 1.5);      ///< centre of the motion in the world [m]
  Vec3 size = Vec3(3, 2, 0.3);        ///< half-extents of the path (x, y) and its vertical amplitude
  double speed = 1.0;                 ///< m/s along the path
  double corner_radius = 0.8;         ///< for the loop paths [m]
  std::string file;                   ///< replay: TUM file or EuRoC ground-truth CSV
  double start_offset_s = 0.0;        ///< replay: skip this much of the file
  double knot_spacing_s = 0.05;       ///< spline knot spacing (replay: smooths the ground truth)
};

/// A spline covering [t0, t0 + duration] (the replayed file must be long enough).
PoseSpline makeTrajectory(const TrajectorySpec& spec, Timestamp t0, double duration_s,
                          const std::filesystem::path& base_dir = {});

}  // namespace mcvio::sim
