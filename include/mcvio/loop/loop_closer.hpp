#pragma once
// Loop closure: keyframes that left the estimator's window go into a database; each is matched
// against the older keyframes near where the odometry (corrected by the loops so far) puts it;
// a match the place's 3D points confirm in four degrees of freedom becomes a loop edge of the
// pose graph, whose solution corrects the trajectory. The estimator is not touched: as in
// VINS-Mono, the corrected trajectory is an output beside the odometry's.
//
// Candidates come from the odometry's own position, not from an appearance vocabulary: the
// drift of a visual-inertial odometry is a few per cent of the distance travelled, so the
// search radius grows with it (loop.search_radius_m + loop.search_radius_per_m per metre), and
// there is no vocabulary to train or ship. A kidnapped rig (lost and restarted elsewhere) is
// not found again this way.
#include <optional>
#include <vector>

#include "mcvio/loop/absolute_pose.hpp"
#include "mcvio/loop/descriptor.hpp"
#include "mcvio/loop/options.hpp"
#include "mcvio/loop/pose_graph.hpp"

namespace mcvio {

struct LoopKeyframe {
  Timestamp t = 0;
  Pose T_world_body;  ///< the odometry's final estimate
  struct Point {
    int slot = 0;  ///< camera slot
    Vec3 bearing = Vec3::UnitZ();
    Descriptor descriptor;
    bool has_position = false;  ///< a landmark the estimator placed
    Vec3 p_world = Vec3::Zero();
  };
  std::vector<Point> points;
};

struct LoopClosure {
  Timestamp t = 0, t_match = 0;  ///< the keyframe and the older one it recognised
  int matches = 0, inliers = 0;
  double shift_m = 0,
         turn_deg = 0;  ///< how far the match puts the keyframe from its odometry pose (in the older one's world)
};

class LoopCloser {
 public:
  /// `T_body_cam`: the cameras' extrinsics by slot.
  LoopCloser(const LoopOptions& options, std::vector<Pose> T_body_cam);

  /// Adds a keyframe (time order); returns the loop it closed, if any.
  std::optional<LoopClosure> add(const LoopKeyframe& keyframe);
  /// Solves the pose graph if loops came in since the last solve.
  void finish();

  const PoseGraph& graph() const { return graph_; }
  const std::vector<LoopClosure>& closures() const { return closures_; }
  /// Maps the odometry's world at time t into the corrected world: interpolated between the
  /// corrections of the keyframes around t; the last keyframe's after it, none before the first.
  Pose correctionAt(Timestamp t) const;
  /// The database's size: what its keyframes' landmarks take (descriptors and positions).
  std::size_t databaseBytes() const;
  /// Matched candidates that the geometry did not confirm.
  std::size_t rejected() const { return rejected_; }
  double solveMs() const { return solve_ms_; }

 private:
  std::optional<LoopClosure> tryCandidate(const LoopKeyframe& query, int q, int candidate);

  LoopOptions o_;
  std::vector<Pose> T_body_cam_;
  PoseGraph graph_;
  // A keyframe as a candidate needs only its landmarks' descriptors and positions: no bearings,
  // no cameras. The positions are floats about the keyframe's own (micrometres within 10 m),
  // and the two arrays are kept apart: 44 bytes a landmark instead of a Point's 96.
  struct Stored {
    Timestamp t = 0;
    Vec3 origin = Vec3::Zero();
    std::vector<Descriptor> descriptors;
    std::vector<Eigen::Vector3f> offsets;
    Vec3 position(std::size_t j) const { return origin + offsets[j].cast<double>(); }
  };
  std::vector<Stored> database_;
  std::vector<double> travelled_m_;      // path length at each keyframe
  std::vector<LoopClosure> closures_;
  int since_solve_ = 0;
  bool unsolved_ = false;
  std::size_t rejected_ = 0;
  double solve_ms_ = 0;
};

}  // namespace mcvio
