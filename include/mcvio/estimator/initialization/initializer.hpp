#pragma once
// Multi-camera visual-inertial initialisation (the paper's Sec. III-C):
//   1. a window of frames (kept when the rotation-compensated parallax since the last kept
//      frame is large enough, at most window_size + 1);
//   2. principal camera selection: cameras by feature count; one qualifies with more than
//      min_tracked_features correspondences to some earlier frame and enough parallax there
//      (rotation-compensated, on bearings at the camera's focal length, so fisheyes work);
//   3. vision-only SfM on the principal camera: five-point RANSAC on bearings between that
//      frame and the newest, triangulation, PnP for the other frames, bundle adjustment;
//   4. body rotations through the extrinsics (eq. 1); gyroscope bias from the relative
//      rotations of all cameras at once (eq. 2: the principal camera's SfM, the others' own
//      five-point rotations between consecutive window frames), then repropagation;
//   5. velocities, gravity and metric scale by linear alignment with the preintegrated IMU,
//      gravity refined on its 2-DoF tangent space; checks on |g| and the scale; with several
//      cameras the subordinate cameras' tracks measure the scale too, through their lever
//      arms (rig_scale.hpp), and a ground robot told its height above the floor measures it
//      from the floor's points (ground_scale.hpp); the alignment fuses those measurements;
//   6. everything rotated into a gravity-aligned world and handed to the estimator as the
//      window's states (the subordinate cameras' positions follow from the extrinsics,
//      eq. 3, and the estimator triangulates all cameras' features).
// A static start (gyro and accelerometer quiet, images not moving) initialises from the
// accelerometer instead. Every failed attempt says which check failed for which camera.
#include <deque>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include "mcvio/estimator/camera_rig.hpp"
#include "mcvio/estimator/estimator.hpp"
#include "mcvio/imu/noise_meter.hpp"

namespace mcvio {

class Preintegration;

/// Velocities, gravity and metric scale from up-to-scale camera positions `pc` (SfM frame),
/// body rotations R in that frame, the preintegrations between consecutive frames
/// (pre[k]: frame k-1 to k; pre[0] unused) and the camera's position in the body, by linear
/// least squares on the preintegration equations. With refine_iterations > 0 and a
/// starting gravity, |g| is held at g_mag and its direction refined on the tangent plane.
/// With accel_bias_sigma > 0 [m/s^2] the accelerometer bias is estimated too, under a
/// zero-mean prior of that standard deviation, along the directions in which the window
/// measures it at least as well as the prior (across gravity only where the window turns).
struct Alignment {
  std::vector<Vec3> velocities;  ///< per frame, SfM frame [m/s]
  Vec3 gravity = Vec3::Zero();   ///< gravity acceleration in the SfM frame (pointing down)
  double scale = 0;              ///< metres per SfM unit
  double scale_sigma = 0;        ///< its standard deviation from the fit's residuals
  /// The accelerometer bias's correction to the integrations' bias (accel_bias_sigma > 0),
  /// along the accel_bias_directions (0-3) the window measured; 0 along the others.
  Vec3 accel_bias = Vec3::Zero();
  int accel_bias_directions = 0;
  double accel_bias_sigma = 0;  ///< its largest standard deviation along those (0: none)
};
/// An independent measurement of the scale (the rig's lever arms, rig_scale.hpp): with it
/// the fit becomes their joint estimate, each weighted by its standard deviation.
struct ScalePrior {
  double scale = 0;
  double sigma = 0;
};
std::optional<Alignment> alignVisualInertial(const std::vector<Mat3>& R, const std::vector<Vec3>& pc,
                                             const std::vector<const Preintegration*>& pre, const Vec3& p_bc,
                                             double g_mag, int refine_iterations,
                                             const std::optional<Vec3>& g_start = std::nullopt,
                                             const std::optional<ScalePrior>& scale_prior = std::nullopt,
                                             double accel_bias_sigma = 0);

struct InitAttempt {
  Timestamp t = 0;
  bool success = false;
  std::string method;   ///< "static" or "visual-inertial"
  int principal = -1;   ///< camera slot
  std::string reason;   ///< why it failed ("cam0: only 12 correspondences", ...)
};

class Initializer {
 public:
  /// `cameras`: config indices (their order = slots, as for the estimator).
  Initializer(const Config& config, std::vector<int> cameras);
  Initializer(const Initializer&) = delete;  // members refer into rig_
  Initializer& operator=(const Initializer&) = delete;
  /// Called for every frame while not initialised, with the IMU received so far. On success
  /// the result holds the newest frame's state and the earlier window frames with theirs.
  std::optional<Initialization> addFrame(Timestamp t, const FrontendFrame& frame, const std::deque<ImuSample>& imu);
  void reset();
  const std::vector<InitAttempt>& attempts() const { return attempts_; }
  /// The last attempt's failure reason (empty if none yet).
  std::string lastFailure() const;

 private:
  struct WindowFrame {
    Timestamp t = 0;
    FrontendFrame frame;
  };
  std::optional<Initialization> tryStatic(const std::deque<ImuSample>& imu);
  std::optional<Initialization> tryVisualInertial(const std::deque<ImuSample>& imu, InitAttempt& attempt);
  double parallaxPx(int slot, const WindowFrame& a, const WindowFrame& b, const std::deque<ImuSample>& imu, int* common,
                    const Vec3& gyro_bias = Vec3::Zero()) const;
  /// The time the window must span: min_window_span_s, or min_window_span_vibrating_s once
  /// the samples received so far show the IMU shaken beyond its configured noise.
  double minWindowSpan(const std::deque<ImuSample>& imu);

  Config config_;
  InitializerOptions opt_;
  CameraRig rig_;
  const std::vector<int>& cameras_;
  const std::vector<double>& focal_;
  const std::vector<Pose>& T_body_cam_;
  std::deque<WindowFrame> window_;
  bool newest_kept_ = true;
  std::string restarted_;  ///< why the window last started again from its newest frame (empty: it did not)
  std::vector<InitAttempt> attempts_;
  ImuNoiseMeter noise_meter_{0.5};  // over the last half second: decided before any window can be complete
  Timestamp noise_fed_until_ = std::numeric_limits<Timestamp>::min();  // the newest sample given to it
  bool vibrating_said_ = false;
};

/// An InitSource running the built-in initializer (static start or visual-inertial).
InitSource makeBuiltinInitSource(const Config& config, std::vector<int> cameras);

}  // namespace mcvio
