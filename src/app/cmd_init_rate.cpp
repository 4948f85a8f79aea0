// `mcvio init-rate`: initialisation success rate per camera subset (the paper's Table V).
#include <fmt/format.h>

#include <memory>

#include "commands.hpp"
#include "mcvio/core/error.hpp"
#include "mcvio/io/calibration_import.hpp"
#include "mcvio/pipeline/init_rate.hpp"
#include "progress.hpp"

namespace mcvio::app {

namespace {

struct InitRateArgs {
  std::string dataset, config, groundtruth, cameras = "", frontend = "cpu";
  std::vector<std::string> set;
  int starts = 30;
  double timeout = 4.0, excited_accel = 0.2;
  bool json = false;
};

int runInitRateCmd(const InitRateArgs& a) {
  InitRateOptions o;
  o.dataset = a.dataset;
  o.config = a.config;
  o.groundtruth = a.groundtruth;
  o.config_set = a.set;
  o.frontend = a.frontend;
  o.starts = a.starts;
  o.timeout_s = a.timeout;
  o.excited_accel_mps2 = a.excited_accel;
  if (!a.cameras.empty() && a.cameras != "default") {
    const Config cfg = configForDataset(a.dataset, std::filesystem::path(a.config), a.set);
    std::vector<int> all;
    for (std::size_t i = 0; i < cfg.cameras.size(); ++i) all.push_back(static_cast<int>(i));
    std::size_t start = 0;
    for (std::size_t i = 0; i <= a.cameras.size(); ++i) {
      if (i < a.cameras.size() && a.cameras[i] != ',') continue;
      const std::string item = a.cameras.substr(start, i - start);
      start = i + 1;
      if (item == "all") {
        o.subsets.push_back(all);
        continue;
      }
      int idx = -1;
      for (std::size_t c = 0; c < cfg.cameras.size(); ++c)
        if (cfg.cameras[c].name == item || std::to_string(c) == item) idx = static_cast<int>(c);
      if (idx < 0) throw Error("--cameras " + a.cameras, "no camera '" + item + "' in the config");
      o.subsets.push_back({idx});
    }
  }
  std::unique_ptr<Progress> bar;
  if (!a.json) o.progress = progressCallback(bar, "init-rate");
  const InitRateResult r = runInitRate(o);
  if (bar) bar->finish();
  if (a.json) {
    fmt::print("{}\n", r.json());
    return 0;
  }
  fmt::print("{:<20} {:>6} {:>9} {:>7} {:>13} {:>11} {:>12} {:>8} {:>17}\n", "cameras", "starts", "successes", "rate", "rate_correct",
             "false_inits", "median_time", "excited", "correct of those");
  for (const auto& s : r.subsets)
    fmt::print("{:<20} {:>6} {:>9} {:>6.0f}% {:>12.0f}% {:>11} {:>10.2f} s {:>8} {:>17}\n", fmt::format("{}", fmt::join(s.cameras, "+")),
               s.starts, s.successes, 100 * s.rate, 100 * s.rate_correct, r.has_groundtruth ? std::to_string(s.false_inits) : "-",
               s.median_time_s, s.excited_starts >= 0 ? std::to_string(s.excited_starts) : "-",
               s.excited_starts > 0 ? fmt::format("{:.0f}%", 100 * s.rate_correct_excited) : "-");
  if (r.has_groundtruth)
    fmt::print("excited: starts whose true motion accelerates by at least {} m/s^2 (gravity excluded) within the timeout\n",
               a.excited_accel);
  return 0;
}

}  // namespace

void addInitRateCommand(CLI::App& app, Commands& commands) {
  auto args = std::make_shared<InitRateArgs>();
  CLI::App* sub = app.add_subcommand("init-rate", "Initialisation success rate from evenly spaced starts, per camera subset");
  sub->add_option("--dataset", args->dataset, "dataset folder, or a ROS bag (with --config)")->required();
  sub->add_option("--config", args->config, "mcvio config (default: the dataset's)");
  addGroundTruthOption(sub, args->groundtruth);
  addSetOption(sub, args->set);
  sub->add_option("--cameras", args->cameras, "subsets, comma-separated: all, or a camera index/name (default: each alone, then all)");
  sub->add_option("--starts", args->starts, "evenly spaced starts")->capture_default_str()->check(positive());
  sub->add_option("--timeout", args->timeout, "seconds of data a start may take")->capture_default_str()->check(positive());
  sub->add_option("--frontend", args->frontend, "front-end backend (cpu:fast for the fast profile)")->capture_default_str();
  sub->add_option("--excited-accel", args->excited_accel,
                  "m/s^2: a start counts as excited when its true motion accelerates this much within the timeout")
      ->capture_default_str();
  sub->add_flag("--json", args->json, "print JSON on stdout");
  commands.push_back({sub, [args] { return runInitRateCmd(*args); }});
}

}  // namespace mcvio::app
