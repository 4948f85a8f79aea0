#pragma once
// mcvio inside another program (a robot's own driver loop, a ROS 2 node): sensor data pushed
// as it arrives, estimates handed back on the caller's thread. The same front-end,
// initializer and estimator as `mcvio run`, without its threads and files: a frame is tracked
// and estimated in the call that makes it complete, which is the call that brings the IMU up
// to its time (the gyro's rotation since the last frame predicts the tracks, and the
// estimator integrates the IMU to the frame). On the 2-core VM of docs/benchmarks.md, with
// two 752x480 cameras (euroc-like), such a call takes 9.6 ms median and 16 ms p95 (both
// cameras tracked, the window solved); the others take microseconds. A caller whose IMU
// callback must not wait that long runs an Odometry on a thread of its own. One Odometry is
// not to be called from two threads at once: drivers on threads of their own hand their data
// to one thread (a queue) or take a lock around the calls.
//
//   mcvio::Odometry odo(mcvio::loadConfig("rig.yaml"));
//   odo.onFrame([](const mcvio::EstimatorFrameResult& r) { if (r.initialized) publish(r.state); });
//   imu driver:    odo.addImu({t, gyro, accel});
//   camera driver: odo.addImages({{0, t0, image0}, {1, t1, image1}});
#include <deque>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "mcvio/core/image.hpp"
#include "mcvio/core/sensor.hpp"
#include "mcvio/estimator/estimator.hpp"
#include "mcvio/frontend/frontend.hpp"
#include "mcvio/io/config.hpp"

namespace mcvio {

class RunLoopClosure;

/// One camera's image as its driver delivers it.
struct OdometryImage {
  int camera = 0;   ///< index into config.cameras
  Timestamp t = 0;  ///< the camera's own stamp; the camera's time_offset_s is added, as the dataset reader does
  ImageU8 image;    ///< 8-bit grey, the calibrated resolution (another size is skipped with a warning)
};

struct OdometryOptions {
  std::vector<int> cameras;  ///< config indices to use; empty = all
  std::string frontend;      ///< cpu, opencv, cuda, auto; empty = the config's frontend.backend
  int frontend_threads = 0;  ///< cameras tracked at once (0 = one per camera)
  /// Replaying a recording: no time budget for a solve (estimator.max_solver_time_s), so the
  /// estimates do not depend on the machine's load — what `mcvio run` does offline.
  bool replay = false;
};

class Odometry {
 public:
  explicit Odometry(const Config& config, OdometryOptions options = {});
  ~Odometry();
  Odometry(const Odometry&) = delete;
  Odometry& operator=(const Odometry&) = delete;

  /// Called for every frame processed (initialised or not, a reset's frame included), in
  /// time order, from inside addImu, addImages, addFrame or flush.
  void onFrame(std::function<void(const EstimatorFrameResult&)> callback);

  /// An IMU sample; stamps must increase (a sample that does not is dropped with a warning).
  /// Returns the newest estimate carried forward to this sample (the IMU-rate output), once
  /// initialised. Frames waiting for the IMU to reach them are processed here.
  std::optional<ImuRateState> addImu(const ImuSample& sample);

  /// The images of one instant, at most one per camera. Processed at once where the IMU has
  /// already reached the earliest of them, else as soon as it does (addImu). A frame not
  /// after the previous one is dropped with a warning naming both times; an image not of its
  /// camera's calibrated size is skipped with one. Throws mcvio::Error for a camera index
  /// outside the config.
  void addImages(std::vector<OdometryImage> images);
  /// The same for a frame already on the IMU clock (what EurocDataset::frames() holds).
  void addFrame(MultiCameraFrame frame);

  /// Processes the frames still waiting for the IMU (the stream has ended), and waits for
  /// loop closure to take the keyframes handed to it.
  void flush();

  bool initialized() const;
  /// Frames received and not yet processed (waiting for the IMU).
  std::size_t pendingFrames() const { return pending_.size(); }
  /// Frames dropped for a stamp not after the previous frame's.
  std::size_t droppedFrames() const { return dropped_frames_; }
  /// Loop closure (config.loop.enable), on a thread of its own as in `mcvio run`: the
  /// correction that maps the odometry's newest estimate into the loop-corrected world
  /// (loopCorrection() * state.T_world_body; identity until a loop is found; a turn about
  /// the vertical and a shift), and the loops closed so far. The estimates themselves stay
  /// the odometry's.
  Pose loopCorrection() const;
  std::size_t loopClosures() const;

  /// The keyframes that left the window since the last call (their final estimates), and the
  /// landmarks that left with them.
  std::vector<NavState> takeFinalizedKeyframes();
  std::vector<MapPoint> takeFinalizedPoints();
  /// The window as it stands.
  std::vector<NavState> windowKeyframes() const;
  std::vector<MapPoint> windowPoints() const;

  const std::string& frontendBackend() const;

 private:
  void process(const MultiCameraFrame& frame);
  void processPending(Timestamp up_to);  ///< the waiting frames up to this time, in order
  void checkCamera(int camera, const char* where) const;

  Config config_;
  std::unique_ptr<Frontend> frontend_;
  std::unique_ptr<Estimator> estimator_;
  std::unique_ptr<RunLoopClosure> loop_;
  std::vector<NavState> finalized_keyframes_;  // kept for takeFinalizedKeyframes (loop closure takes them per frame)
  std::vector<MapPoint> finalized_points_;
  std::deque<MultiCameraFrame> pending_;
  std::optional<Timestamp> last_imu_t_, last_frame_t_;
  std::size_t dropped_frames_ = 0;
  std::function<void(const EstimatorFrameResult&)> on_frame_;
};

}  // namespace mcvio
