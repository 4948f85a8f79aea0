#pragma once
// Trajectory evaluation as the field computes it: association of stamps (evo's nearest
// neighbour, or the TUM benchmark's greedy unique pairs), SE(3)/Sim(3) Umeyama alignment and
// the 4-DoF position-and-yaw alignment used for VIO, absolute trajectory error (translation
// and rotation) and relative pose error over path-length segments as evo defines it.
#include <filesystem>
#include <limits>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "mcvio/io/trajectory_io.hpp"

namespace mcvio::eval {

enum class Alignment { None, SE3, Sim3, PosYaw };
enum class Association { Evo, Tum, Index };

std::optional<Alignment> parseAlignment(const std::string& s);
std::string alignmentName(Alignment a);

struct Stats {
  double rmse = 0, mean = 0, median = 0, std = 0, min = 0, max = 0;
  std::size_t count = 0;
};
/// numpy semantics: population std, median the mean of the two middle values for even n.
Stats computeStats(std::vector<double> values);

/// Index pairs (gt, est).
///  Evo:   each stamp of the shorter trajectory to the nearest stamp of the longer one,
///         kept if |dt| <= max_diff (evo's associate_trajectories; ties go to the first).
///  Tum:   all pairs with |dt| < max_diff, taken greedily by increasing |dt|, each stamp at
///         most once (TUM associate.py; repeated stamps collapse to their last row first).
///  Index: i with i (KITTI).
std::vector<std::pair<std::size_t, std::size_t>> associate(const Trajectory& gt, const Trajectory& est, Association mode,
                                                           double max_diff_s);

/// The similarity that maps `src` onto `dst`: dst ~ scale * R * src + t.
struct Similarity {
  Pose T;  ///< rotation and translation
  double scale = 1.0;
  Vec3 apply(const Vec3& p) const { return scale * (T.R() * p) + T.p(); }
};
/// Umeyama (1991) least squares; with_scale = false gives SE(3).
Similarity umeyama(const std::vector<Vec3>& src, const std::vector<Vec3>& dst, bool with_scale);
/// Rotation about z (gravity) and translation only, least squares.
Similarity alignPosYaw(const std::vector<Vec3>& src, const std::vector<Vec3>& dst);

struct AteResult {
  std::size_t pairs = 0;
  Alignment alignment = Alignment::SE3;
  Similarity align;
  Stats trans;    ///< m
  Stats rot_deg;  ///< angle of R_gt^T R_est (after alignment), degrees
  std::vector<double> trans_errors, rot_errors_deg;  ///< per associated pair, in their order
};

struct RpeResult {
  double delta = 0;  ///< segment length [m]
  std::size_t pairs = 0;
  Stats trans, rot_deg;
  std::vector<double> trans_errors, rot_errors_deg;  ///< per pair of segment ends
};

struct EvalResult {
  AteResult ate;
  std::vector<RpeResult> rpe;
};

EvalResult evaluate(const Trajectory& gt, const Trajectory& est, Alignment alignment, Association association,
                    double max_diff_s, const std::vector<double>& rpe_deltas);

/// An estimator that resets starts a new world frame each time: one alignment across a reset
/// measures how far apart two arbitrary frames are. Here the estimate is cut at `splits`
/// (sorted; a pose at or after a split opens the next stretch), each stretch is evaluated on
/// its own (its own alignment, its own RPE segments) and `pooled` holds the statistics of all
/// their pairs together (its `align` is unused). Stretches with fewer than 3 associated poses
/// are left out (counted in skipped_poses); throws mcvio::Error if none is left.
struct Stretch {
  Timestamp from = 0, to = 0;  ///< first and last pose of the stretch
  /// The span of its world frame: from the split before it (or the beginning of time) to the
  /// split after it, exclusive (or the end). A landmark hosted in a frame in that span was
  /// estimated in this frame, also before the stretch's first pose: the initializer's frames
  /// precede the first pose it outputs.
  Timestamp frame_from = std::numeric_limits<Timestamp>::min(), frame_to = std::numeric_limits<Timestamp>::max();
  EvalResult result;
};
struct StretchedEval {
  std::vector<Stretch> stretches;
  EvalResult pooled;
  std::size_t skipped_poses = 0;
};
/// The stretch in whose world frame a pose or a landmark hosted at t lies (frame_from <= t <
/// frame_to), or nullptr (a stretch left out for too few poses).
const Stretch* stretchAt(const std::vector<Stretch>& stretches, Timestamp t);

StretchedEval evaluateStretches(const Trajectory& gt, const Trajectory& est, const std::vector<Timestamp>& splits,
                                Alignment alignment, Association association, double max_diff_s,
                                const std::vector<double>& rpe_deltas);

/// The times of the `# reset at t=<seconds>: ...` comment lines `mcvio run` writes into
/// trajectory.tum where the estimator reset (empty for other files).
std::vector<Timestamp> readResetMarkers(const std::filesystem::path& path);

}  // namespace mcvio::eval
