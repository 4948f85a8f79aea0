// `mcvio run`: the whole system over a dataset, with its outputs and a summary.
#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <memory>

#include "commands.hpp"
#include "mcvio/core/error.hpp"
#include "mcvio/io/calibration_import.hpp"
#include "mcvio/pipeline/pipeline.hpp"
#include "progress.hpp"

namespace mcvio::app {

namespace {

struct RunArgs {
  std::string dataset, config, out, frontend, init = "auto", groundtruth;
  std::vector<int> cameras;
  std::vector<std::string> faults, set;
  double start = 0, duration = 0;
  bool realtime = false, json = false, quiet = false;
};

std::string ms(const Summary& s) { return fmt::format("median {:.2f} ms, p95 {:.2f} ms", s.median, s.p95); }

int runRun(const RunArgs& a) {
  PipelineOptions o;
  o.dataset = a.dataset;
  o.config = a.config;
  o.groundtruth = a.groundtruth;
  o.config_set = a.set;
  o.out = a.out;
  o.frontend = a.frontend;
  o.cameras = a.cameras;
  o.realtime = a.realtime;
  o.init = a.init;
  o.start_s = a.start;
  o.duration_s = a.duration;
  if (!a.faults.empty()) {
    const Config cfg = configForDataset(a.dataset, std::filesystem::path(a.config), a.set);
    for (const auto& f : a.faults) o.faults.push_back(parseStreamFault(f, cfg));
  }
  std::unique_ptr<Progress> bar;
  if (!a.json && !a.quiet) o.progress = progressCallback(bar, a.realtime ? "run (real time)" : "run");
  const RunSummary s = runPipeline(o);
  if (bar) bar->finish();
  if (a.json) {
    fmt::print("{}\n", s.json());
    return 0;
  }
  fmt::print("frames {} (estimated {}), keyframes {}, map points {}\n", s.frames, s.estimated_frames, s.keyframes,
             s.map_points);
  fmt::print("initialised at {}\n", s.initialized_at_s ? fmt::format("{:.2f} s", *s.initialized_at_s) : "never");
  fmt::print("failures/resets {}{}\n", s.failures.size(), s.failures.empty() ? "" : ": " + fmt::format("{}", fmt::join(s.failures, "; ")));
  if (s.imu_gaps_bridged > 0)
    fmt::print("IMU gaps bridged on vision {} ({:.2f} s in all)\n", s.imu_gaps_bridged, s.imu_bridged_s);
  if (s.blind_spells > 0)
    fmt::print("every camera blind, the IMU alone carrying the estimate: {} spell(s), {:.2f} s in all\n", s.blind_spells, s.blind_s);
  if (s.rest_spells > 0)
    fmt::print("at rest, a zero-velocity factor holding the state: {} stretch(es), {:.2f} s in all\n", s.rest_spells, s.rest_s);
  if (s.imuNoiseRaised())
    fmt::print("IMU noise from its samples (median): accelerometer {:.3g} m/s^2/sqrt(Hz) (configured {:.3g}), gyroscope {:.3g} "
               "rad/s/sqrt(Hz) (configured {:.3g})\n",
               s.accel_noise_used, s.accel_noise_configured, s.gyro_noise_used, s.gyro_noise_configured);
  fmt::print("dropped frames {}\n", s.dropped_frames);
  if (s.repeated_images > 0)
    fmt::print("repeated camera images left out {} (a camera that repeats its last image)\n", s.repeated_images);
  for (std::size_t c = 0; c < s.cameras.size(); ++c)
    fmt::print("front-end {} CPU per frame: {}\n", s.cameras[c], ms(s.frontend_cpu_ms_per_camera[c]));
  fmt::print("front-end ({}{}) CPU per frame, all cameras: {}\n", s.frontend, s.frontend_profile.empty() ? "" : ", " + s.frontend_profile,
             ms(s.frontend_cpu_ms_per_frame));
  fmt::print("back-end per optimisation: {} (CPU {})\n", ms(s.backend_ms_per_optimization),
             ms(s.backend_cpu_ms_per_optimization));
  // Offline the whole dataset is handed over as fast as it can be read, so frames wait in the
  // queue behind the estimator and this is mostly that wait; --realtime measures the latency
  // a sensor would see.
  fmt::print("latency image -> pose: {}{}\n", ms(s.latency_ms),
             a.realtime ? "" : " (offline: mostly the wait in the queue; --realtime for a sensor's latency)");
  fmt::print("real-time factor {:.1f} ({:.1f} s of data in {:.1f} s)\n", s.realtime_factor, s.duration_s, s.wall_s);
  if (s.ate_rmse_m) {
    fmt::print("ATE RMSE {:.4f} m (posyaw alignment, {} poses", *s.ate_rmse_m, s.ate_pairs);
    if (s.ate_stretches.size() > 1) {
      fmt::print("; {} stretches between resets, each aligned on its own:", s.ate_stretches.size());
      for (std::size_t k = 0; k < s.ate_stretches.size(); ++k) {
        const auto& g = s.ate_stretches[k];
        fmt::print("{} {:.4f} m over {} poses from t={:.3f} s", k ? ";" : "", g.rmse_m, g.pairs, g.from_s);
      }
    }
    fmt::print(")\n");
  }
  if (s.cloud)
    fmt::print("point cloud: {} of {} landmarks within {:.2f} m of the map's surface, RMSE {:.4f} m, median {:.4f} m; "
               "after ICP {} and {:.4f} m{}\n",
               s.cloud->registered, s.cloud->points, RunSummary::kCloudMaxDistM, s.cloud->rmse_m, s.cloud->median_m,
               s.cloud->icp_registered, s.cloud->icp_rmse_m,
               s.cloud->unaligned ? fmt::format(" ({} in no aligned stretch left out)", s.cloud->unaligned) : "");
  if (s.loop) {
    fmt::print(
        "loop closure: {} loops over {} keyframes ({} matched places not confirmed, {} loops dropped by the graph); "
        "pose graph {:.0f} ms in all, database {:.1f} MB",
        s.loop->closures, s.loop->keyframes, s.loop->rejected, s.loop->dropped, s.loop->solve_ms, s.loop->database_mb);
    if (s.loop->ate_rmse_m) fmt::print("; ATE RMSE {:.4f} m corrected (trajectory_loop.tum)", *s.loop->ate_rmse_m);
    fmt::print("\n");
  }
  if (!a.out.empty()) fmt::print("outputs in {}\n", a.out);
  return 0;
}

}  // namespace

void addRunCommand(CLI::App& app, Commands& commands) {
  auto args = std::make_shared<RunArgs>();
  CLI::App* sub =
      app.add_subcommand("run", "Run the visual-inertial odometry over a dataset (EuRoC/ASL folder or ROS bag)");
  sub->add_option("--dataset", args->dataset, "dataset folder, or a ROS bag (with --config)")->required();
  sub->add_option("--config", args->config, "mcvio config (default: DATASET/mcvio.yaml, else the EuRoC sensor.yaml files)");
  addGroundTruthOption(sub, args->groundtruth);
  addSetOption(sub, args->set);
  sub->add_option("--frontend", args->frontend, "cpu, opencv, cuda, auto or groundtruth (default: the config's); cpu:fast / cuda:fast for the fast profile");
  sub->add_option("--cameras", args->cameras, "camera indices, e.g. 0,1 (default: all)")->delimiter(',');
  sub->add_option("--out", args->out, "output folder (trajectories, points, timing, summary)");
  sub->add_flag("--realtime", args->realtime, "replay at sensor rate; drop frames when behind");
  sub->add_option("--init", args->init, "auto or groundtruth")->capture_default_str();
  sub->add_option("--start", args->start, "start this many seconds into the sequence")->check(nonNegative());
  sub->add_option("--duration", args->duration, "run this many seconds (default: to the end)")->check(positive());
  sub->add_option("--fault", args->faults,
                  "inject a fault: drop:CAM:FROM:TO, black:CAM:FROM:TO, freeze:CAM:FROM:TO or imu-gap:FROM:TO (seconds from the start)");
  sub->add_flag("--json", args->json, "print the summary as JSON on stdout");
  sub->add_flag("--quiet", args->quiet, "no progress display");
  commands.push_back({sub, [args] { return runRun(*args); }});
}

}  // namespace mcvio::app
