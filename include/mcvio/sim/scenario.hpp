#pragma once
// Scenarios: what to simulate (scene, trajectory, duration, seed, cameras, IMU, rendering),
// as YAML files documented in docs/simulator.md. The built-in ones ship inside the binary.
#include <cstdint>
#include <filesystem>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "mcvio/io/config.hpp"
#include "mcvio/sim/imu_synth.hpp"
#include "mcvio/sim/renderer.hpp"
#include "mcvio/sim/scene.hpp"
#include "mcvio/sim/trajectory.hpp"

namespace mcvio::sim {

struct Scenario {
  std::string name;
  std::string description;
  double duration_s = 10.0;
  std::uint64_t seed = 1;
  SceneSpec scene;
  TrajectorySpec trajectory;
  std::vector<CameraConfig> cameras;
  ImuConfig imu;
  ImuSynthOptions imu_synth;        ///< rate, noise on/off, initial biases (seed comes from `seed`)
  std::string imu_source = "synthetic";  ///< synthetic | real
  std::string real_imu_file;        ///< real: an EuRoC imu0/data.csv
  RenderOptions render;
  bool write_depth = true;
  double map_density = 40.0;        ///< ground-truth map points per square metre of textured surface
  std::filesystem::path base_dir;   ///< relative paths are resolved against it
  std::string text;                 ///< the YAML as read
};

/// Names of the built-in scenarios (euroc-like, helmet-fisheye, corridor, quad, mono,
/// euroc-v101-real-imu).
std::vector<std::string> builtinScenarioNames();
/// A built-in name or a scenario file; errors name the file, key and line.
Scenario loadScenario(const std::string& name_or_file);
Scenario parseScenario(const std::string& text, const std::string& source, const std::filesystem::path& base_dir);
/// The text of a built-in scenario, or nullopt.
std::optional<std::string> builtinScenarioText(const std::string& name);

/// Paths written as "data:REL" are resolved in $MCVIO_DATA, ../shared/data, or the source
/// tree's ../shared/data; throws naming the path when none has it.
std::filesystem::path resolveDataPath(const std::string& path, const std::filesystem::path& base_dir);

struct SimulateOptions {
  int threads = 0;                  ///< 0 = all cores
  std::function<void(std::size_t done, std::size_t total)> progress;
};

struct SimulateSummary {
  std::size_t images = 0, imu_samples = 0, map_points = 0;
  std::vector<std::size_t> frames_per_camera;
  double wall_s = 0, cpu_s = 0;
};

/// A scenario that replays a recorded flight with its own IMU (`imu.source: real`): the
/// flight's trajectory from its start (+ start_offset_s) for duration_s, the IMU samples in
/// that span and the ground truth at them (the recorded biases interpolated).
struct RealImuFlight {
  Timestamp t0 = 0;
  PoseSpline trajectory;
  std::vector<ImuSample> imu;
  std::vector<GroundTruthState> truth;
};
RealImuFlight loadRealImuFlight(const Scenario& scenario, double duration_s);

/// Writes the EuRoC folder DIR/mav0/... plus DIR/mcvio.yaml, DIR/map.ply, DIR/scenario.yaml,
/// and range images DIR/mav0/camK/depth/<t>.png when enabled.
SimulateSummary simulate(const Scenario& scenario, const std::filesystem::path& out_dir, const SimulateOptions& options = {});

/// The mcvio config that describes the simulated rig.
Config scenarioConfig(const Scenario& scenario);

}  // namespace mcvio::sim
