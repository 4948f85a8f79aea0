#pragma once
// The keyframes' pose graph in four degrees of freedom (position and heading; roll and pitch
// stay the odometry's, which gravity holds), as VINS-Mono's: edges between each keyframe and
// its `neighbours` predecessors carry the odometry's relative poses, loop edges what
// recognising a place measured, under a Cauchy loss. The solution is a correction per
// keyframe, a turn about the vertical and a shift, which carries to the frames after it.
#include <memory>
#include <vector>

#include "mcvio/core/geometry.hpp"
#include "mcvio/core/time.hpp"
#include "mcvio/loop/heading.hpp"

namespace mcvio {

// An odometry edge's standard deviations grow with the distance it spans (the odometry's
// drift is per metre travelled), from a floor for keyframes that hardly moved.
struct PoseGraphOptions {
  int neighbours = 4;                      ///< odometry edges from each keyframe back
  double odometry_sigma_m = 0.005;         ///< floor
  double odometry_sigma_per_m = 0.02;      ///< position, per metre the edge spans
  double odometry_sigma_yaw_rad = 2e-4;    ///< floor
  double odometry_sigma_yaw_per_m = 2e-3;  ///< heading, per metre
  /// A loop edge's information is its measurement's (AbsolutePose::information), widened by
  /// these in every direction, so that no loop is believed beyond them; without a measured
  /// information they are its sigmas.
  double loop_sigma_m = 0.01;
  double loop_sigma_yaw_rad = 1e-3;
  /// After a solve, loop edges whose residual exceeds this many sigmas are dropped (a place
  /// recognised wrongly) and the graph solved again without them.
  double loop_outlier_sigmas = 5;
  int max_iterations = 50;
};

class PoseGraph {
 public:
  explicit PoseGraph(PoseGraphOptions options = {});
  ~PoseGraph();
  PoseGraph(const PoseGraph&) = delete;
  PoseGraph& operator=(const PoseGraph&) = delete;

  /// Adds a keyframe with its odometry pose (time order); returns its index.
  int addNode(Timestamp t, const Pose& T_world_body);
  /// A loop: node `to`'s body pose measured in node `from`'s world (the odometry's world as
  /// it was at `from`); its rotation's roll and pitch are taken to be the odometry's.
  /// `information`: of the measurement's [psi, p_world] (zero: the loop sigmas alone).
  void addLoop(int from, int to, const Pose& T_world_to, const Eigen::Matrix4d& information = Eigen::Matrix4d::Zero());
  /// Solves; node 0 stays where the odometry put it. Returns the solver's wall time [ms].
  double optimize();

  int size() const;
  std::size_t loops() const;
  /// Loop edges dropped as outliers so far.
  std::size_t droppedLoops() const;
  Timestamp time(int i) const;
  const Pose& odometry(int i) const;
  /// The node's corrected pose.
  Pose pose(int i) const;
  /// corrected * odometry^-1: maps the odometry's world at node i into the corrected one.
  Pose correction(int i) const;
  /// The last node at or before t, or -1.
  int nodeAtOrBefore(Timestamp t) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace mcvio
