#pragma once
// Trajectory files: TUM (t[s] x y z qx qy qz qw), EuRoC ground-truth CSV and VINS vio.csv
// (t[ns], p, q wxyz, ...), KITTI (3x4 row-major, no time: poses are indexed).
#include <filesystem>
#include <optional>
#include <string_view>
#include <vector>

#include "mcvio/core/sensor.hpp"

namespace mcvio {

struct StampedPose {
  Timestamp t = 0;
  Pose pose;  ///< T_world_body
};
using Trajectory = std::vector<StampedPose>;

enum class TrajectoryFormat { Tum, EurocCsv, Kitti };

std::string_view trajectoryFormatName(TrajectoryFormat f);
std::optional<TrajectoryFormat> parseTrajectoryFormat(std::string_view name);  ///< tum, euroc, vins, kitti
/// From the first data row: commas -> EuRoC/VINS CSV, 8 numbers -> TUM, 12 -> KITTI.
TrajectoryFormat detectTrajectoryFormat(const std::filesystem::path& path);

/// Reads any format (detected unless given). Timestamps must not decrease; equal stamps are
/// kept (KITTI: index i gets t = i seconds). Errors name file and line.
Trajectory readTrajectory(const std::filesystem::path& path, std::optional<TrajectoryFormat> format = std::nullopt);
/// The full EuRoC state_groundtruth_estimate0 rows (velocity and biases when present).
std::vector<GroundTruthState> readEurocGroundTruth(const std::filesystem::path& path);

/// Pose at t, interpolated between the two states around it (slerp and lerp); nullopt
/// outside the states' time span. States must be sorted by time.
std::optional<Pose> poseAt(const std::vector<GroundTruthState>& states, Timestamp t);

void writeTum(const std::filesystem::path& path, const Trajectory& trajectory);
void writeKitti(const std::filesystem::path& path, const Trajectory& trajectory);
/// EuRoC state_groundtruth_estimate0 layout with header (also what VINS' vio.csv holds first).
void writeEurocGroundTruth(const std::filesystem::path& path, const std::vector<GroundTruthState>& states);
/// That layout's header line and one row (no newline), for writers that stream it.
extern const char* const kEurocStateHeader;
std::string eurocStateRow(const GroundTruthState& s);

}  // namespace mcvio
