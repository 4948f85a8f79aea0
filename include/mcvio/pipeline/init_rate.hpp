#pragma once
// `mcvio init-rate`: the paper's initialisation experiment (its Table V). The system is
// started at N evenly spaced times of a sequence; a start succeeds if the initializer
// succeeds within `timeout_s` of data. Done for each camera alone and for all together. With
// ground truth, a success is false when its gravity direction is off by more than 3 deg or
// its scale by more than 10 %.
//
// The front-end runs once over the sequence and every start reads its tracks from the start
// on (a tracker's state before the start changes nothing the initializer uses: it only
// looks at correspondences inside its own window).
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "mcvio/io/config.hpp"

namespace mcvio {

struct InitRateOptions {
  std::filesystem::path dataset, config;
  std::filesystem::path groundtruth;    ///< empty: the dataset's own (EurocReaderOptions::groundtruth)
  std::vector<std::string> config_set;  ///< "key.path=value" over the config (withSettings)
  std::string frontend = "cpu";
  std::vector<std::vector<int>> subsets;  ///< camera index sets; empty = each alone, then all
  int starts = 30;
  double timeout_s = 4.0;
  double max_gravity_error_deg = 3.0;
  double max_scale_error = 0.10;
  /// A start is "excited" when its true motion accelerates at least this much (gravity
  /// excluded) somewhere in its timeout window: below it the IMU cannot give the scale, and
  /// cameras without overlap moving in pure translation cannot either.
  double excited_accel_mps2 = 0.2;
  std::function<void(std::size_t done, std::size_t total)> progress;
};

struct InitStartResult {
  double start_s = 0;
  bool success = false;
  double time_s = 0;                ///< data time from the start to the initialisation
  std::string method;               ///< static / visual-inertial
  double gravity_error_deg = -1;    ///< -1 without ground truth
  double scale_error = -1;          ///< |s - 1|; -1 where not measurable (static start)
  double scale_rel_sigma = 0;       ///< the alignment's own scale uncertainty (relative)
  double motion_accel_mps2 = -1;    ///< the true motion's largest acceleration in the timeout window; -1 without ground truth
  bool correct = false;
  std::string last_failure;         ///< for a start that never initialised
};

struct InitRateSubset {
  std::vector<std::string> cameras;
  int starts = 0, successes = 0, false_inits = 0, correct = 0;
  double rate = 0, rate_correct = 0, median_time_s = 0;
  int excited_starts = -1, excited_correct = 0;  ///< -1 without ground truth
  double rate_correct_excited = 0;               ///< correct among the excited starts
  std::vector<InitStartResult> runs;
};

struct InitRateResult {
  bool has_groundtruth = false;
  std::vector<InitRateSubset> subsets;
  std::string json() const;
};

InitRateResult runInitRate(const InitRateOptions& options);

}  // namespace mcvio
