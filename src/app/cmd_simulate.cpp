// `mcvio simulate`: render a scenario into an EuRoC folder.
#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <memory>

#include "commands.hpp"
#include "mcvio/core/error.hpp"
#include "mcvio/sim/scenario.hpp"
#include "progress.hpp"

namespace mcvio::app {

namespace {

struct SimulateArgs {
  std::string scenario, out;
  double duration = 0;
  long long seed = -1;
  int threads = 0;
  bool no_depth = false, list = false;
};

int runSimulate(const SimulateArgs& a) {
  if (a.list) {
    for (const auto& n : sim::builtinScenarioNames()) {
      const auto sc = sim::loadScenario(n);
      fmt::print("{:<22} {}\n", n, sc.description);
    }
    return 0;
  }
  if (a.scenario.empty() || a.out.empty()) throw Error("simulate", "--scenario and --out are required (or --list)");
  sim::Scenario sc = sim::loadScenario(a.scenario);
  if (a.duration > 0) sc.duration_s = a.duration;
  if (a.seed >= 0) sc.seed = static_cast<std::uint64_t>(a.seed);
  if (a.no_depth) sc.write_depth = false;
  spdlog::info("simulating '{}' for {:.1f} s (seed {}) into {}", sc.name, sc.duration_s, sc.seed, a.out);
  sim::SimulateOptions opt;
  opt.threads = a.threads;
  std::unique_ptr<Progress> bar;
  opt.progress = progressCallback(bar, "rendering");
  const auto s = sim::simulate(sc, a.out, opt);
  if (bar) bar->finish();
  fmt::print("simulated {} images ({}), {} IMU samples, {} map points in {:.1f} s wall, {:.1f} s CPU ({:.1f} images/s/core)\n",
             s.images, fmt::join(s.frames_per_camera, " + "), s.imu_samples, s.map_points, s.wall_s, s.cpu_s,
             s.cpu_s > 0 ? s.images / s.cpu_s : 0.0);
  fmt::print("dataset: {}  (config {}/mcvio.yaml)\n", a.out, a.out);
  return 0;
}

}  // namespace

void addSimulateCommand(CLI::App& app, Commands& commands) {
  auto args = std::make_shared<SimulateArgs>();
  CLI::App* sub = app.add_subcommand("simulate", "Render a simulated multi-camera dataset (EuRoC format) from a scenario");
  sub->add_option("--scenario", args->scenario, "built-in name (see --list) or scenario YAML file");
  sub->add_option("--out", args->out, "output folder");
  sub->add_option("--duration", args->duration, "seconds (overrides the scenario)")->check(positive());
  sub->add_option("--seed", args->seed, "random seed (overrides the scenario)");
  sub->add_option("--threads", args->threads, "render threads (default: all cores)")->check(positive());
  sub->add_flag("--no-depth", args->no_depth, "do not write the range images");
  sub->add_flag("--list", args->list, "list the built-in scenarios");
  commands.push_back({sub, [args] { return runSimulate(*args); }});
}

}  // namespace mcvio::app
