#pragma once
// `mcvio run`: the dataset's sensor stream through the front-end and the estimator, each in
// its own thread, joined by bounded queues. Offline (default) nothing is dropped and the run
// goes as fast as the slowest stage; real-time replays at sensor rate and drops frames when
// the stages fall behind, reporting each drop. Outputs are written as they are produced, so
// a run stopped by an error keeps everything estimated until then.
#include <filesystem>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "mcvio/estimator/estimator.hpp"
#include "mcvio/frontend/track_quality.hpp"
#include "mcvio/io/config.hpp"

namespace mcvio {

/// A fault injected into the stream (tests, robustness benchmarks): a camera's images
/// missing or black over a time span, or the IMU missing over a span. Times in seconds from
/// the start of the sequence.
struct StreamFault {
  enum class Kind { DropCamera, BlackCamera, FreezeCamera, ImuGap } kind = Kind::DropCamera;
  int camera = 0;  ///< config camera index (camera faults)
  double from_s = 0, to_s = 0;
};
/// Parses "drop:CAM:FROM:TO", "black:CAM:FROM:TO", "freeze:CAM:FROM:TO" (the last image before
/// FROM repeated) or "imu-gap:FROM:TO" (CAM: index or name).
StreamFault parseStreamFault(const std::string& text, const Config& config);

struct PipelineOptions {
  std::filesystem::path dataset;
  std::filesystem::path config;     ///< empty: the dataset's own (see configForDataset)
  std::filesystem::path groundtruth;    ///< empty: the dataset's own (EurocReaderOptions::groundtruth)
  std::vector<std::string> config_set;  ///< "key.path=value" over the config (withSettings)
  std::filesystem::path out;        ///< output folder; empty = no files
  std::string frontend;             ///< empty = config's frontend.backend
  std::vector<int> cameras;         ///< config indices; empty = all
  bool realtime = false;
  std::string init = "auto";        ///< auto | groundtruth
  double start_s = 0, duration_s = 0;  ///< part of the sequence (0 = to the end)
  int frontend_threads = 0;         ///< cameras tracked at once (0 = one per camera)
  std::vector<StreamFault> faults;
  std::function<void(std::size_t done, std::size_t total)> progress;
};

struct RunSummary {
  std::string dataset;  ///< absolute path
  std::string groundtruth;  ///< absolute path of the ground truth named by --groundtruth; empty if none
  std::string frontend;
  std::string frontend_profile;  ///< the cpu / cuda trackers' profile (accurate, fast); empty for other backends
  std::vector<std::string> cameras;
  std::size_t frames = 0, estimated_frames = 0, keyframes = 0, optimizations = 0, dropped_frames = 0;
  std::optional<double> initialized_at_s;  ///< seconds from the start of the data used
  std::string init_source;                 ///< how the (first) initialisation was made
  std::vector<std::string> failures;       ///< "t=...: reason"
  std::size_t repeated_images = 0;         ///< camera images equal to their camera's previous one, left out
  std::size_t imu_gaps_bridged = 0;        ///< IMU gaps the cameras carried across (estimator.max_imu_bridge_s); not one that ended in a reset
  double imu_bridged_s = 0;                ///< their time, in all
  /// Spells of estimated frames in which every camera was blind (estimator.min_tracked_landmarks),
  /// carried by the IMU alone (up to estimator.max_blind_time_s, then a reset), and their time
  /// in all: from the last frame that saw to the first that tracks again (or the reset).
  std::size_t blind_spells = 0;
  double blind_s = 0;
  /// Stretches of frames at rest (a zero-velocity factor held each), and their time in all:
  /// each such frame's interval from the frame before it.
  std::size_t rest_spells = 0;
  double rest_s = 0;
  /// The IMU's white-noise densities: as configured, and the median over the optimised frames
  /// of those the estimator used (raised where the samples show more,
  /// estimator.imu_noise_from_data) [m/s^2/sqrt(Hz), rad/s/sqrt(Hz)].
  double accel_noise_configured = 0, accel_noise_used = 0;
  double gyro_noise_configured = 0, gyro_noise_used = 0;
  /// Whether the samples raised a density (used is 0 where no frame was optimised).
  bool imuNoiseRaised() const {
    return (accel_noise_used > 0 && accel_noise_used != accel_noise_configured) ||
           (gyro_noise_used > 0 && gyro_noise_used != gyro_noise_configured);
  }
  double duration_s = 0, wall_s = 0, realtime_factor = 0;  ///< duration_s: from the data's start to its last camera frame
  Summary frontend_cpu_ms_per_frame, frontend_wall_ms_per_frame;
  std::vector<Summary> frontend_cpu_ms_per_camera;
  Summary backend_ms_per_optimization, backend_cpu_ms_per_optimization, backend_ms_per_frame;
  Summary latency_ms;                      ///< image arrival to pose out
  /// posyaw alignment, when ground truth exists. A reset starts a new world frame, so each
  /// stretch between resets is aligned on its own and this is the RMSE over all their pairs.
  std::optional<double> ate_rmse_m;
  std::size_t ate_pairs = 0;
  struct AteStretch {
    double from_s = 0, to_s = 0;  ///< data time of its first and last pose [s since epoch]
    double rmse_m = 0;
    std::size_t pairs = 0;
  };
  std::vector<AteStretch> ate_stretches;  ///< one per stretch between resets that could be aligned
  std::size_t map_points = 0;
  /// The landmarks against the dataset's map (`map.ply`, which the simulator writes), the
  /// paper's point-cloud figure: each stretch's points through that stretch's ATE alignment,
  /// registered within kCloudMaxDistM of the map's surface (eval::evaluateRunCloud); without
  /// ICP (the map as the run built it, drift included) and after point-to-plane ICP (its shape).
  static constexpr double kCloudMaxDistM = 0.1;
  struct Cloud {
    std::size_t points = 0, registered = 0, unaligned = 0;
    double rmse_m = 0, median_m = 0;  ///< of the registered points' distances
    std::size_t icp_registered = 0;
    double icp_rmse_m = 0;            ///< the same after ICP
  };
  std::optional<Cloud> cloud;
  /// Loop closure (loop.enable): keyframes in its pose graph, loops closed, matched places the
  /// geometry refused, loops the solved graph dropped, the solves' time, the keyframe database's
  /// size, and the ATE of trajectory_loop.tum (posyaw, stretch by stretch as ate_rmse_m).
  struct Loop {
    std::size_t keyframes = 0, closures = 0, rejected = 0, dropped = 0;
    double solve_ms = 0, database_mb = 0;
    std::optional<double> ate_rmse_m;
  };
  std::optional<Loop> loop;
  std::string json() const;
};

/// Runs the pipeline; writes outputs to options.out if set. Throws mcvio::Error on bad input
/// (after writing what was estimated).
RunSummary runPipeline(const PipelineOptions& options);

/// Ground-truth state at t (pose and velocity interpolated, biases from the nearest sample),
/// or nullopt outside the ground truth or across a gap of more than 50 ms.
std::optional<NavState> groundTruthAt(const std::vector<GroundTruthState>& gt, Timestamp t);

}  // namespace mcvio
