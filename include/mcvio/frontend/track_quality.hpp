#pragma once
// Quality figures of a front-end run, per camera and overall: features per frame, new
// features, track lengths, spread (occupancy of an 8x8 grid), and — where the simulator's
// range images and ground truth exist — the error of every frame-to-frame track against the
// true correspondence, and each track's drift: its position against the true projection of
// the point it started on (what a back-end sees over a track's life; frame-to-frame errors
// that do not cancel add up in it).
#include <filesystem>
#include <map>
#include <optional>
#include <vector>

#include "mcvio/frontend/tracker.hpp"
#include "mcvio/io/config.hpp"

namespace mcvio {

struct Summary {
  double mean = 0, median = 0, p95 = 0;
  std::size_t count = 0;
};
Summary summarize(std::vector<double> values);

/// The simulator's range image (mm along the ray; see docs/simulator.md).
struct RangeImage {
  int width = 0, height = 0;
  std::vector<std::uint16_t> mm;
  /// Range in metres at a sub-pixel position, or nullopt on a depth edge or missing surface
  /// (the 3x3 neighbourhood must agree to 5%, else the true correspondence is ambiguous).
  std::optional<double> at(const Vec2& px) const;
};

class TrackQuality {
 public:
  /// `T_world_cam` of the cameras at each image come from ground truth when given.
  void addFrame(const CameraFeatures& cf, int width, int height);
  /// Adds the true-correspondence errors of the tracks continued in `curr` from `prev`, given
  /// the range image of the previous image and both camera poses.
  void addTrackErrors(const CameraFeatures& prev, const CameraFeatures& curr, const RangeImage& prev_range,
                      const Pose& T_world_cam_prev, const Pose& T_world_cam_curr, const CameraModel& model);
  /// Call at the end: tracks still alive count with their current length.
  void finish();

  Summary features() const { return summarize(features_); }
  Summary newFeatures() const { return summarize(new_features_); }
  Summary trackLength() const { return summarize(track_lengths_); }
  /// Side of the occupancy grid (cells of width/8 x height/8).
  static constexpr int kGrid = 8;
  /// Mean share of the grid's cells holding a feature.
  double gridOccupancy() const { return summarize(occupancy_).mean; }
  /// The same counting only tracked features (seen in an earlier frame as well): corners that
  /// are detected and lost at once — on a fisheye's image-circle edge, say — do not count.
  double gridOccupancyTracked() const { return summarize(occupancy_tracked_).mean; }
  /// Per cell, row by row (kGrid x kGrid), the share of frames in which it held a feature.
  std::vector<double> cellOccupancy() const;
  bool hasTrackErrors() const { return !errors_.empty(); }
  Summary trackError() const { return summarize(errors_); }
  double outlierRate(double threshold_px = 2.0) const;
  /// Drift of every continued track (all ages) against its first true point.
  Summary trackDrift() const { return summarize(drift_); }
  /// The drift's component along the point's true image displacement since the track began,
  /// as a fraction of that displacement (tracks moved more than 5 px): negative = the track
  /// falls behind its point. A systematic lag makes the scene look farther and the motion
  /// smaller to the back-end, whatever the drift's size.
  struct Lag {
    double mean_fraction = 0;   ///< mean of the signed fractions
    double behind_share = 0;    ///< share of samples more than 10 % of the displacement behind
    double ahead_share = 0;     ///< ... and ahead
    std::size_t count = 0;
  };
  Lag trackLag() const;

 private:
  std::vector<double> features_, new_features_, track_lengths_, occupancy_, occupancy_tracked_, errors_;
  std::vector<int> cell_frames_ = std::vector<int>(kGrid * kGrid, 0);  // frames each cell held a feature
  std::map<std::uint64_t, int> alive_;  // id -> length, of the last frame's features
  std::vector<double> drift_, lag_;
  struct Start {
    Vec3 world;     // the true point under the track's first observation
    Vec2 truth0;    // its true pixel then (the first observation's pixel)
  };
  std::map<std::uint64_t, Start> anchors_;  // by track id
};

}  // namespace mcvio
