// `simulate()`: trajectory -> IMU and ground truth -> scene -> rendered images, written as an
// EuRoC folder with the matching mcvio config, a ground-truth map and range images.
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <exception>
#include <fstream>
#include <mutex>
#include <thread>

#include <yaml-cpp/yaml.h>

#include "mcvio/core/error.hpp"
#include "mcvio/io/euroc_reader.hpp"
#include "mcvio/io/image_io.hpp"
#include "mcvio/io/trajectory_io.hpp"
#include "mcvio/sim/scenario.hpp"

namespace fs = std::filesystem;

namespace mcvio::sim {

namespace {

// Simulated sequences start at a Unix-epoch-like time, as real datasets do.
constexpr Timestamp kSyntheticStart = 1'600'000'000LL * kNanosPerSecond;

std::uint64_t mix(std::uint64_t a, std::uint64_t b) {
  std::uint64_t x = a * 0x9E3779B97F4A7C15ULL ^ (b + 0x632BE59BD9B4E019ULL + (a << 6) + (a >> 2));
  x ^= x >> 31;
  x *= 0xBF58476D1CE4E5B9ULL;
  return x ^ (x >> 29);
}

void writeText(const fs::path& p, const std::string& text) {
  fs::create_directories(p.parent_path());
  std::ofstream out(p);
  out << text;
  if (!out) throw Error(p.string(), "write failed");
}

std::string num(double v) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.17g", v);
  return buf;
}

std::string list(const std::vector<double>& v) {
  std::string s = "[";
  for (std::size_t i = 0; i < v.size(); ++i) s += (i ? ", " : "") + num(v[i]);
  return s + "]";
}

// EuRoC's sensor.yaml for a camera; models EuRoC has no name for are written with mcvio's
// name (mcvio.yaml beside the dataset is what mcvio reads first anyway).
std::string cameraSensorYaml(const CameraConfig& c) {
  const Mat4 T = c.T_body_cam.matrix();
  std::string s = "%YAML:1.0\n# written by mcvio simulate\nsensor_type: camera\ncomment: simulated " + c.name + "\n";
  s += "T_BS:\n  cols: 4\n  rows: 4\n  data: [";
  for (int i = 0; i < 16; ++i) s += (i ? ", " : "") + num(T(i / 4, i % 4));
  s += "]\nrate_hz: " + num(c.rate_hz) + "\nresolution: [" + std::to_string(c.width) + ", " + std::to_string(c.height) + "]\n";
  if (c.model == CameraModelType::PinholeRadtan || c.model == CameraModelType::KannalaBrandt) {
    s += "camera_model: pinhole\nintrinsics: " + list(c.intrinsics) + "\ndistortion_model: " +
         (c.model == CameraModelType::PinholeRadtan ? "radial-tangential" : "equidistant") +
         "\ndistortion_coefficients: " + list(c.distortion.empty() ? std::vector<double>{0, 0, 0, 0} : c.distortion) + "\n";
  } else {
    s += "camera_model: " + std::string(cameraModelName(c.model)) + "\nintrinsics: " + list(c.intrinsics) +
         "\ndistortion_model: none\ndistortion_coefficients: " + list(c.distortion) + "\n";
  }
  return s;
}

std::string imuSensorYaml(const ImuConfig& i) {
  return "%YAML:1.0\n# written by mcvio simulate\nsensor_type: imu\ncomment: simulated IMU\nT_BS:\n  cols: 4\n  rows: 4\n"
         "  data: [1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0]\n"
         "rate_hz: " + num(i.rate_hz) + "\ngyroscope_noise_density: " + num(i.gyro_noise_density) +
         "\ngyroscope_random_walk: " + num(i.gyro_random_walk) + "\naccelerometer_noise_density: " +
         num(i.accel_noise_density) + "\naccelerometer_random_walk: " + num(i.accel_random_walk) + "\n";
}

void writeImuCsv(const fs::path& p, const std::vector<ImuSample>& samples) {
  fs::create_directories(p.parent_path());
  std::FILE* f = std::fopen(p.string().c_str(), "w");
  if (!f) throw Error(p.string(), "cannot write file");
  std::fprintf(f, "#timestamp [ns],w_RS_S_x [rad s^-1],w_RS_S_y [rad s^-1],w_RS_S_z [rad s^-1],"
                  "a_RS_S_x [m s^-2],a_RS_S_y [m s^-2],a_RS_S_z [m s^-2]\n");
  for (const auto& s : samples)
    std::fprintf(f, "%lld,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g\n", static_cast<long long>(s.t), s.gyro.x(), s.gyro.y(),
                 s.gyro.z(), s.accel.x(), s.accel.y(), s.accel.z());
  if (std::fclose(f) != 0) throw Error(p.string(), "write failed");
}

// Linear interpolation of the real ground truth's biases at time t.
void realBiases(const std::vector<GroundTruthState>& gt, Timestamp t, Vec3& bg, Vec3& ba) {
  auto it = std::lower_bound(gt.begin(), gt.end(), t, [](const GroundTruthState& s, Timestamp x) { return s.t < x; });
  if (it == gt.begin()) { bg = it->bias_gyro; ba = it->bias_accel; return; }
  if (it == gt.end()) { bg = gt.back().bias_gyro; ba = gt.back().bias_accel; return; }
  const auto& b = *it;
  const auto& a = *(it - 1);
  const double f = static_cast<double>(t - a.t) / static_cast<double>(b.t - a.t);
  bg = (1 - f) * a.bias_gyro + f * b.bias_gyro;
  ba = (1 - f) * a.bias_accel + f * b.bias_accel;
}

// The scenario file with the values actually simulated (command-line overrides of the
// duration, seed and range-image output applied), so the dataset can be reproduced from it.
std::string scenarioAsUsed(const Scenario& sc) {
  YAML::Node root = YAML::Load(sc.text);
  root["duration_s"] = sc.duration_s;
  root["seed"] = static_cast<long long>(sc.seed);
  root["output"]["depth"] = sc.write_depth;
  YAML::Emitter out;
  out << root;
  return "# scenario '" + sc.name + "' as simulated by mcvio\n" + std::string(out.c_str()) + "\n";
}

struct RenderJob {
  int camera;
  Timestamp t;
  std::uint64_t index;
};

}  // namespace

RealImuFlight loadRealImuFlight(const Scenario& sc, double duration_s) {
  TrajectorySpec spec = sc.trajectory;
  spec.file = resolveDataPath(spec.file, sc.base_dir).string();
  const auto gt = readEurocGroundTruth(spec.file);
  RealImuFlight f;
  f.t0 = gt.front().t + fromSeconds(spec.start_offset_s);
  f.trajectory = makeTrajectory(spec, f.t0, duration_s);
  const Timestamp t_end = f.t0 + fromSeconds(duration_s);
  for (const auto& s : readEurocImu(resolveDataPath(sc.real_imu_file, sc.base_dir)))
    if (s.t >= f.t0 && s.t <= t_end) f.imu.push_back(s);
  if (f.imu.empty()) throw Error(sc.real_imu_file, "no IMU samples in the simulated time span");
  for (const auto& s : f.imu) {
    const SplineState st = f.trajectory.evaluate(s.t);
    GroundTruthState g{s.t, st.T_world_body, st.v_world, Vec3::Zero(), Vec3::Zero()};
    realBiases(gt, s.t, g.bias_gyro, g.bias_accel);
    f.truth.push_back(g);
  }
  return f;
}

SimulateSummary simulate(const Scenario& sc, const fs::path& out, const SimulateOptions& opt) {
  const auto wall0 = std::chrono::steady_clock::now();
  const std::clock_t cpu0 = std::clock();
  SimulateSummary summary;
  const fs::path mav0 = out / "mav0";
  fs::create_directories(mav0);

  // 1. Trajectory, IMU and ground truth.
  Timestamp t0;
  PoseSpline traj;
  std::vector<ImuSample> imu;
  std::vector<GroundTruthState> truth;
  const Duration duration = fromSeconds(sc.duration_s);
  if (sc.imu_source == "real") {
    RealImuFlight flight = loadRealImuFlight(sc, sc.duration_s);
    t0 = flight.t0;
    traj = std::move(flight.trajectory);
    imu = std::move(flight.imu);
    truth = std::move(flight.truth);
  } else {
    t0 = kSyntheticStart;
    TrajectorySpec spec = sc.trajectory;
    if (spec.type == "replay") spec.file = resolveDataPath(spec.file, sc.base_dir).string();
    // A second of margin on both sides so that camera time offsets and blur stay on the spline.
    traj = makeTrajectory(spec, t0 - kNanosPerSecond, sc.duration_s + 2.0);
    ImuSynthOptions io = sc.imu_synth;
    io.seed = mix(sc.seed, 1);
    auto res = synthesizeImu(traj, t0, t0 + duration, sc.imu, io);
    imu = std::move(res.samples);
    truth = std::move(res.truth);
  }
  writeImuCsv(mav0 / "imu0" / "data.csv", imu);
  writeText(mav0 / "imu0" / "sensor.yaml", imuSensorYaml(sc.imu));
  writeEurocGroundTruth(mav0 / "state_groundtruth_estimate0" / "data.csv", truth);
  summary.imu_samples = imu.size();

  // 2. Scene, ground-truth map, config and the scenario as used.
  const Scene scene = buildScene(sc.scene, &traj);
  const PointCloud map = scene.samplePoints(sc.map_density, mix(sc.seed, 2));
  writePly(out / "map.ply", map);
  summary.map_points = map.points.size();
  Config config = scenarioConfig(sc);
  // A ground robot's body stays at its trajectory's height above the floor: a mounting
  // constant its user knows, and the initializer's scale where the IMU has none.
  if (sc.trajectory.type == "ground-robot")
    config.initializer.ground_height_m = sc.trajectory.center.z() - scene.floorZ();
  saveConfig(config, out / "mcvio.yaml");
  writeText(out / "scenario.yaml", scenarioAsUsed(sc));

  // 3. Images: one job per camera frame, spread over worker threads; every job's noise is
  // seeded from (seed, camera, frame) so the output does not depend on the thread count.
  std::vector<RenderJob> jobs;
  std::vector<CameraRenderer> renderers;
  std::vector<CameraModelPtr> models;
  for (std::size_t k = 0; k < sc.cameras.size(); ++k) {
    const CameraConfig& c = sc.cameras[k];
    models.push_back(c.makeModel());
    renderers.emplace_back(*models.back());
    std::string csv = "#timestamp [ns],filename\n";
    std::size_t n = 0;
    for (std::uint64_t j = 0;; ++j) {
      const Timestamp t = t0 + static_cast<Timestamp>(std::llround(static_cast<double>(j) * 1e9 / c.rate_hz));
      if (t > t0 + duration) break;
      jobs.push_back({static_cast<int>(k), t, j});
      csv += std::to_string(t) + "," + std::to_string(t) + ".png\n";
      ++n;
    }
    summary.frames_per_camera.push_back(n);
    writeText(mav0 / c.folder / "data.csv", csv);
    writeText(mav0 / c.folder / "sensor.yaml", cameraSensorYaml(c));
    fs::create_directories(mav0 / c.folder / "data");
    if (sc.write_depth) fs::create_directories(mav0 / c.folder / "depth");
  }

  std::atomic<std::size_t> next{0}, done{0};
  std::mutex progress_mutex;
  std::exception_ptr failure;
  std::atomic<bool> failed{false};
  auto worker = [&] {
    ImageU8 image;
    std::vector<std::uint16_t> range;
    while (!failed) {
      const std::size_t i = next++;
      if (i >= jobs.size()) break;
      const RenderJob& job = jobs[i];
      try {
        const CameraConfig& c = sc.cameras[static_cast<std::size_t>(job.camera)];
        // The image stamped t_cam shows the world at t_imu = t_cam + offset.
        const Timestamp t_imu = job.t + fromSeconds(c.time_offset_s);
        std::vector<Pose> poses;
        const int blur = sc.render.motion_blur_samples;
        for (int s = 0; s < blur; ++s) {
          const double f = blur == 1 ? 0.0 : static_cast<double>(s) / (blur - 1) - 0.5;
          poses.push_back(traj.pose(t_imu + fromSeconds(f * sc.render.exposure_time_s)) * c.T_body_cam);
        }
        const double gain = 1.0 + sc.render.exposure_variation * std::sin(2 * M_PI * toSeconds(job.t - t0) / 7.3 + job.camera);
        renderers[static_cast<std::size_t>(job.camera)].render(scene, poses, gain, sc.render,
                                                              mix(mix(sc.seed, 3 + job.camera), job.index), image,
                                                              sc.write_depth ? &range : nullptr);
        const std::string name = std::to_string(job.t) + ".png";
        writePng(mav0 / c.folder / "data" / name, image);
        if (sc.write_depth) writePng16(mav0 / c.folder / "depth" / name, image.width, image.height, range);
      } catch (...) {
        std::lock_guard lock(progress_mutex);
        if (!failure) failure = std::current_exception();
        failed = true;
        break;
      }
      const std::size_t d = ++done;
      if (opt.progress) {
        std::lock_guard lock(progress_mutex);
        opt.progress(d, jobs.size());
      }
    }
  };
  const int threads = opt.threads > 0 ? opt.threads : std::max(1u, std::thread::hardware_concurrency());
  std::vector<std::thread> pool;
  for (int i = 1; i < threads; ++i) pool.emplace_back(worker);
  worker();
  for (auto& t : pool) t.join();
  if (failure) std::rethrow_exception(failure);
  summary.images = jobs.size();
  summary.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
  summary.cpu_s = static_cast<double>(std::clock() - cpu0) / CLOCKS_PER_SEC;
  return summary;
}

}  // namespace mcvio::sim
