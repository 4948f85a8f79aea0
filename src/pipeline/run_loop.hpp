#pragma once
// `mcvio run`'s loop closure (loop/loop_closer.hpp) on a thread of its own: the back-end hands
// it each keyframe twice — when it is made (the images are still there: descriptors) and when
// it leaves the window (its final pose and its landmarks' positions) — and the thread matches
// and solves in keyframe order, so the result is the same however the threads run. Nothing
// goes back to the estimator.
#include <atomic>
#include <condition_variable>
#include <map>
#include <mutex>
#include <optional>
#include <thread>
#include <unordered_map>
#include <vector>

#include "mcvio/core/bounded_queue.hpp"
#include "mcvio/estimator/estimator.hpp"
#include "mcvio/io/trajectory_io.hpp"
#include "mcvio/loop/loop_closer.hpp"

namespace mcvio {

class RunLoopClosure {
 public:
  /// `cameras`: the run's config camera indices (slot order).
  RunLoopClosure(const Config& config, const std::vector<int>& cameras);
  ~RunLoopClosure();
  RunLoopClosure(const RunLoopClosure&) = delete;
  RunLoopClosure& operator=(const RunLoopClosure&) = delete;

  /// After the estimator took a frame: the frame's features and images (still decoded), its
  /// result, and the landmarks and keyframes it finalised with it (takeFinalized*).
  void frameDone(const EstimatorFrameResult& r, const FrontendFrame& features, const MultiCameraFrame& images,
                 const std::vector<MapPoint>& new_points, const std::vector<NavState>& new_keyframes);
  /// The stream's end: the last finalised landmarks and keyframes, then the window's (its
  /// keyframes go in too); waits for the thread and solves the graph once more if loops came
  /// in since.
  void finish(const std::vector<MapPoint>& new_points, const std::vector<NavState>& new_keyframes,
              const std::vector<NavState>& window_keyframes, const std::vector<MapPoint>& window_points);
  /// Waits until the thread has taken every keyframe handed over so far (it goes on).
  void drain();

  /// After finish() only (the thread has stopped).
  const LoopCloser& closer() const { return closer_; }
  /// While it runs (any thread): the newest keyframe's correction — what maps the odometry's
  /// newest pose into the corrected world — and the loops closed so far.
  struct Live {
    Pose correction;
    std::size_t closures = 0;
  };
  Live live() const;
  std::size_t keyframes() const { return closer_.graph().size(); }
  /// The trajectory carried into the corrected world.
  Trajectory corrected(const Trajectory& odometry) const;

 private:
  void take(const LoopKeyframe& kf);  // on the thread
  /// A frame the estimator just made a keyframe: its features' descriptors, from the frame's
  /// images and the estimate's gravity.
  void keyframeMade(const FrontendFrame& frame, const MultiCameraFrame& images, const NavState& state);
  /// Landmarks the estimator finalised at frame time `t` (their positions for the keyframes
  /// that saw them).
  void pointsFinalized(const std::vector<MapPoint>& points, Timestamp t);
  /// Keyframes that left the window (or, at the end, are still in it), oldest first.
  void keyframesFinalized(const std::vector<NavState>& keyframes, const std::vector<MapPoint>& window_points = {});

  struct Pending {
    Timestamp t;
    std::vector<std::pair<std::uint64_t, LoopKeyframe::Point>> points;  // feature id, point
  };
  std::vector<CameraModelPtr> models_;  // by slot
  std::vector<int> cameras_;
  std::vector<Pose> T_body_cam_;
  std::map<Timestamp, Pending> pending_;
  struct Position {
    Vec3 p;
    Timestamp finalized;
  };
  // Only while a keyframe that may have seen the landmark waits: a run of an hour would
  // otherwise keep every landmark twice.
  std::unordered_map<std::uint64_t, Position> positions_;
  LoopCloser closer_;
  BoundedQueue<LoopKeyframe> queue_;
  std::thread thread_;
  bool finished_ = false;
  std::atomic<bool> failed_{false};  // the thread met an error: said once, the rest skipped
  mutable std::mutex live_mutex_;
  std::condition_variable live_cv_;
  Live live_;
  std::size_t submitted_ = 0, processed_ = 0;  // keyframes handed over / taken (processed_ under live_mutex_)
};

}  // namespace mcvio
