#pragma once
// `mcvio bench backend`: the back-end experiment of issue #6 in one command. One run of a
// 60 s sequence is a chaotic figure (the same estimator's ATE moves by ±15 % with small
// changes of its input), so the sequence is cut into N evenly spaced windows, each run from
// a ground-truth start, and every camera subset is run on the same windows: all cameras,
// each camera alone, and — on simulated data with range images — all cameras fed the
// simulator's true tracks with its pixel noise. Comparisons are of medians over windows and
// of per-window ratios (paired: the same window for both). Where the dataset has its map
// (map.ply), each run's landmarks are measured against it too: the paper's Table IV.
#include <cmath>
#include <filesystem>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "mcvio/frontend/track_quality.hpp"

namespace mcvio {

struct BackendBenchOptions {
  std::filesystem::path dataset, config;
  std::filesystem::path groundtruth;    ///< empty: the dataset's own (EurocReaderOptions::groundtruth)
  std::vector<std::string> config_set;  ///< "key.path=value" over the config (withSettings)
  std::string frontend = "cpu";
  int windows = 5;
  double window_s = 30.0;
  bool true_tracks = true;  ///< add the groundtruth-front-end subset where the dataset allows it
  std::function<void(std::size_t done, std::size_t total)> progress;
};

struct BackendBenchSubset {
  std::string name;               ///< "cam0+cam1", "cam0", "true tracks"
  std::string frontend;
  std::vector<int> cameras;       ///< config indices
  std::vector<double> ate_m;      ///< per window (NaN where the window has no estimate)
  std::vector<double> start_s;    ///< per window
  Summary ate;                    ///< over the windows with an estimate
  double ate_min_m = 0, ate_max_m = 0;  ///< likewise (NaN when no window has one)
  Summary backend_ms;             ///< median: of the windows' medians; p95: of their p95s
  std::size_t resets = 0;
  /// The paper's point-cloud figure (RunSummary::cloud) per window, where the dataset has its
  /// map.ply (NaN where a window has none), and the medians over the windows.
  std::vector<double> cloud_points, cloud_registered, cloud_rmse_m, cloud_icp_rmse_m;
  double cloud_points_median = NAN, cloud_registered_median = NAN, cloud_rmse_median_m = NAN, cloud_icp_rmse_median_m = NAN;
};

struct BackendBenchResult {
  std::string dataset;
  int windows = 0;
  double window_s = 0;
  std::vector<BackendBenchSubset> subsets;  ///< all cameras first, then each alone, then true tracks
  std::string true_tracks_skipped;          ///< why there is no true-track subset (empty if there is)
  bool has_map = false;                     ///< the dataset has map.ply: the subsets carry the point-cloud figures
  /// Median over windows of ATE(all cameras) / ATE(true tracks), and of ATE(all) / min over
  /// single cameras of their ATE in the same window.
  std::optional<double> ratio_to_true_tracks, ratio_to_best_single;
  std::string json() const;
};

BackendBenchResult runBackendBench(const BackendBenchOptions& options);

}  // namespace mcvio
