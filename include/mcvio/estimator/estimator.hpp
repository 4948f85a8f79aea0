#pragma once
// The tightly coupled multi-camera sliding-window estimator (the paper's eq. 5): the states of
// up to `window_size` keyframes plus the newest frame, the inverse depths of the landmarks of
// all cameras, IMU factors between consecutive frames, bearing factors weighted per camera
// (alpha_i = (N_i / N_max)^2) under a Cauchy loss, and a prior from marginalization.
//
// Per frame: preintegrate the IMU since the previous frame and predict; add the features;
// decide whether the frame is a keyframe (rotation-compensated parallax against the last
// keyframe, or too few tracks); drop the previous newest frame if it was not a keyframe
// (its IMU interval merges into the new one's, its observations go); triangulate; optimise;
// remove outliers; check for failure; when the window holds more than window_size keyframes,
// marginalize the oldest into the prior. Only keyframes' factors enter a prior, so the
// newest (possibly non-key) frame can always be dropped without touching it.
#include <deque>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "mcvio/core/geometry.hpp"
#include "mcvio/core/sensor.hpp"
#include "mcvio/frontend/frontend.hpp"
#include "mcvio/imu/preintegration.hpp"
#include "mcvio/io/config.hpp"

namespace mcvio {

/// The body state: pose in the world (gravity along -z), velocity, IMU biases.
struct NavState {
  Timestamp t = 0;
  Pose T_world_body;
  Vec3 v_world = Vec3::Zero();
  Vec3 bias_accel = Vec3::Zero();
  Vec3 bias_gyro = Vec3::Zero();
};

/// The IMU-rate output: the newest estimate carried forward on the IMU samples since it.
struct ImuRateState {
  NavState state;
  /// The cameras do not anchor `state`: every camera is blind and the IMU alone carries the
  /// estimate (a blind spell), or the estimator reset and has not started again, and `state`
  /// is the last good estimate carried on the IMU. Either way for at most
  /// estimator.max_blind_time_s after the cameras last anchored it; after that, nothing is
  /// output until the new start. A consumer that cannot fly on this should hold or hand over.
  bool dead_reckoned = false;
};

/// A starting state: the frame's, and optionally the states of earlier frames (with their
/// features) that become the first window; `sigmas` are the standard deviations of
/// [p, theta, v, b_a, b_g] of the prior on the oldest of them (it also fixes the gauge);
/// theta is the rotation's error in the world frame (x, y: tilt; z: yaw).
struct Initialization {
  NavState state;
  Vec15 sigmas = Vec15::Constant(1e-3);
  std::string source;  ///< "groundtruth", "static", "visual-inertial", ... for the log
  double scale_rel_sigma = 0;  ///< visual-inertial: the alignment's scale standard deviation / scale
  std::vector<std::pair<FrontendFrame, NavState>> history;  ///< oldest first, before `state`
};

/// Asked for a starting state at a frame's (state) time while the estimator is not
/// initialised, with the IMU samples received so far (the last 30 s at most).
using InitSource =
    std::function<std::optional<Initialization>(Timestamp t, const FrontendFrame& frame, const std::deque<ImuSample>& imu)>;

struct EstimatorFrameResult {
  Timestamp t = 0;                ///< the frame's state time (IMU clock)
  bool initialized = false;       ///< `state` is an estimate
  bool just_initialized = false;  ///< initialised at this frame
  std::string init_source;
  NavState state;
  bool keyframe = false;
  std::vector<int> tracked;       ///< per camera slot: landmarks with depth seen in this frame
  int landmarks = 0;              ///< with depth, in the window
  int iterations = 0;
  bool settled = false;           ///< the solve went on to convergence (estimator.settle_error_px)
  double solve_wall_ms = 0, solve_cpu_ms = 0;  ///< the optimisation alone
  double wall_ms = 0, cpu_ms = 0;              ///< all of addFrame (marginalization included)
  bool optimized = false;
  double imu_bridged_s = 0;       ///< seconds of this frame's interval in an IMU gap, carried by vision
  bool blind = false;             ///< every camera below estimator.min_tracked_landmarks tracked: the IMU alone carried this frame
  bool at_rest = false;           ///< the rig stood still since the previous frame: a zero-velocity factor held it
  double accel_noise_density = 0;  ///< [m/s^2/sqrt(Hz)] the noise model of this frame's IMU interval
  double gyro_noise_density = 0;   ///< [rad/s/sqrt(Hz)] (estimator.imu_noise_from_data); 0 at a start
  std::string failure;            ///< non-empty: a failure was detected here and the estimator reset
};

struct MapPoint {
  std::uint64_t id = 0;
  int camera = 0;
  int observations = 0;
  Vec3 p_world = Vec3::Zero();
  Timestamp t_host = 0;  ///< time of the window frame it is anchored in (after a reset, tells which world frame it is in)
};

/// Moves a start made in a world frame of its own (the initializer's: arbitrary position and
/// yaw, gravity's roll and pitch) into the frame of an earlier estimate: its states turned
/// about the vertical and shifted so that its first state (the oldest history frame's, else
/// `init.state`) has `last`'s position and heading. `last` should be at that state's time
/// (the estimator carries its last good estimate there on the IMU). The heading is the turn
/// about z nearest to the two attitudes' relative rotation, whatever the body axes.
void continueFrom(Initialization& init, const NavState& last);

class Estimator {
 public:
  /// `cameras`: config camera indices the front-end delivers (their order = camera slots).
  Estimator(const Config& config, std::vector<int> cameras);
  ~Estimator();
  Estimator(const Estimator&) = delete;
  Estimator& operator=(const Estimator&) = delete;

  void setInitSource(InitSource source);
  /// Adds an IMU sample (time order; out-of-order or duplicate samples are dropped with a
  /// warning). Returns the IMU-rate state propagated from the newest estimate; after a reset,
  /// until the new start, the last good one dead-reckoned (flagged) for a while, then nothing.
  std::optional<ImuRateState> addImu(const ImuSample& s);
  /// Processes a frame's features. Needs the IMU up to the frame's time (held otherwise).
  EstimatorFrameResult addFrame(const FrontendFrame& frame);

  bool initialized() const;
  /// The newest estimate's gyro bias (for the front-end's rotation prediction).
  std::optional<Vec3> gyroBias() const;
  /// Keyframe states that left the window since the last call (their final estimates).
  std::vector<NavState> takeFinalizedKeyframes();
  /// Keyframe states still in the window.
  std::vector<NavState> windowKeyframes() const;
  /// Landmarks whose host left the window since the last call (final estimates, seen at
  /// least three times).
  std::vector<MapPoint> takeFinalizedPoints();
  std::vector<MapPoint> windowPoints() const;
  int resets() const;
  /// Per-camera time offset corrections [s] and extrinsics (estimated when enabled).
  std::vector<double> timeOffsets() const;
  std::vector<Pose> extrinsics() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace mcvio
