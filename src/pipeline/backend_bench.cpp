#include "mcvio/pipeline/backend_bench.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <nlohmann/json.hpp>

#include "mcvio/core/error.hpp"
#include "mcvio/io/calibration_import.hpp"
#include "mcvio/io/euroc_reader.hpp"
#include "mcvio/pipeline/pipeline.hpp"

namespace mcvio {

namespace {

double medianOf(std::vector<double> v) {
  v.erase(std::remove_if(v.begin(), v.end(), [](double x) { return !std::isfinite(x); }), v.end());
  if (v.empty()) return std::numeric_limits<double>::quiet_NaN();
  return summarize(std::move(v)).median;
}

}  // namespace

BackendBenchResult runBackendBench(const BackendBenchOptions& o) {
  if (o.windows < 1) throw Error("--windows", "must be at least 1");
  if (!(o.window_s > 0)) throw Error("--window", "must be positive");
  const Config cfg = configForDataset(o.dataset, o.config, o.config_set);
  EurocReaderOptions ro;
  ro.groundtruth = o.groundtruth;
  const EurocDataset ds = EurocDataset::open(o.dataset, cfg, ro);
  if (!ds.hasGroundTruth())
    throw Error(o.dataset.string(),
                "bench backend needs ground truth (mav0/state_groundtruth_estimate0, or --groundtruth FILE)");
  if (ds.frames().empty()) throw Error(o.dataset.string(), "no frames");
  const double length = toSeconds(ds.frames().back().t - ds.frames().front().t);
  if (length < o.window_s)
    throw Error(o.dataset.string(), fmt::format("the sequence ({:.1f} s) is shorter than one window ({:.1f} s)", length, o.window_s));

  BackendBenchResult r;
  r.dataset = std::filesystem::absolute(o.dataset).string();
  r.windows = o.windows;
  r.window_s = o.window_s;
  r.has_map = std::filesystem::exists(o.dataset / "map.ply");
  auto subset = [&](std::string name, std::string frontend, std::vector<int> cams) {
    BackendBenchSubset b;
    b.name = std::move(name);
    b.frontend = std::move(frontend);
    b.cameras = std::move(cams);
    r.subsets.push_back(std::move(b));
  };
  std::vector<int> all;
  std::string all_name;
  for (int c : ds.cameras()) {
    all.push_back(c);
    all_name += (all_name.empty() ? "" : "+") + cfg.cameras.at(static_cast<std::size_t>(c)).name;
  }
  subset(all_name, o.frontend, all);
  if (all.size() > 1)
    for (int c : all) subset(cfg.cameras.at(static_cast<std::size_t>(c)).name, o.frontend, {c});
  if (o.true_tracks && isRosBagPath(o.dataset)) {
    r.true_tracks_skipped = "a bag carries no range images (the true-track subset needs a simulated folder)";
  } else if (o.true_tracks) {
    // The groundtruth front-end needs the simulator's map and every camera's range images.
    std::string missing;
    if (!std::filesystem::exists(o.dataset / "map.ply")) missing = (o.dataset / "map.ply").string();
    for (int c : all) {
      const auto& cc = cfg.cameras.at(static_cast<std::size_t>(c));
      const auto depth = o.dataset / "mav0" / (cc.folder.empty() ? cc.name : cc.folder) / "depth";
      if (missing.empty() && !std::filesystem::is_directory(depth)) missing = depth.string();
    }
    if (missing.empty()) subset("true tracks", "groundtruth", all);
    else r.true_tracks_skipped = "no " + missing + " (simulate with range images for the true-track subset)";
  }

  const std::size_t total = r.subsets.size() * static_cast<std::size_t>(o.windows);
  std::size_t done = 0;
  for (auto& s : r.subsets) {
    std::vector<double> medians, p95s;
    for (int k = 0; k < o.windows; ++k) {
      PipelineOptions p;
      p.dataset = o.dataset;
      p.config = o.config;
      // The odometry is what is measured: loop closure off (it does not change the odometry's
      // estimates, only takes a core), unless the caller's settings turn it on.
      p.config_set = {"loop.enable=false"};
      p.config_set.insert(p.config_set.end(), o.config_set.begin(), o.config_set.end());
      p.groundtruth = o.groundtruth;
      p.frontend = s.frontend;
      p.cameras = s.cameras;
      p.init = "groundtruth";
      p.start_s = o.windows == 1 ? 0.0 : (length - o.window_s) * k / (o.windows - 1);
      p.duration_s = o.window_s;
      const RunSummary run = runPipeline(p);
      s.start_s.push_back(p.start_s);
      s.ate_m.push_back(run.ate_rmse_m ? *run.ate_rmse_m : std::numeric_limits<double>::quiet_NaN());
      s.resets += run.failures.size();
      const double nan = std::numeric_limits<double>::quiet_NaN();
      s.cloud_points.push_back(run.cloud ? double(run.cloud->points) : nan);
      s.cloud_registered.push_back(run.cloud ? double(run.cloud->registered) : nan);
      s.cloud_rmse_m.push_back(run.cloud ? run.cloud->rmse_m : nan);
      s.cloud_icp_rmse_m.push_back(run.cloud ? run.cloud->icp_rmse_m : nan);
      if (run.backend_ms_per_optimization.count > 0) {
        medians.push_back(run.backend_ms_per_optimization.median);
        p95s.push_back(run.backend_ms_per_optimization.p95);
      }
      if (o.progress) o.progress(++done, total);
    }
    std::vector<double> finite;
    for (double a : s.ate_m)
      if (std::isfinite(a)) finite.push_back(a);
    s.ate_min_m = finite.empty() ? NAN : *std::min_element(finite.begin(), finite.end());
    s.ate_max_m = finite.empty() ? NAN : *std::max_element(finite.begin(), finite.end());
    s.ate = summarize(std::move(finite));
    s.backend_ms.median = medianOf(medians);
    s.backend_ms.p95 = medianOf(p95s);
    s.backend_ms.count = medians.size();
    s.cloud_points_median = medianOf(s.cloud_points);
    s.cloud_registered_median = medianOf(s.cloud_registered);
    s.cloud_rmse_median_m = medianOf(s.cloud_rmse_m);
    s.cloud_icp_rmse_median_m = medianOf(s.cloud_icp_rmse_m);
  }
  // Paired ratios, window by window.
  const auto& a = r.subsets.front().ate_m;
  if (r.true_tracks_skipped.empty() && o.true_tracks) {
    std::vector<double> q;
    for (int k = 0; k < o.windows; ++k) q.push_back(a[k] / r.subsets.back().ate_m[k]);
    r.ratio_to_true_tracks = medianOf(q);
  }
  if (all.size() > 1) {
    std::vector<double> q;
    for (int k = 0; k < o.windows; ++k) {
      double best = std::numeric_limits<double>::infinity();
      for (std::size_t i = 1; i <= all.size(); ++i) best = std::min(best, r.subsets[i].ate_m[k]);
      q.push_back(a[k] / best);
    }
    r.ratio_to_best_single = medianOf(q);
  }
  return r;
}

std::string BackendBenchResult::json() const {
  nlohmann::json j;
  j["dataset"] = dataset;
  j["windows"] = windows;
  j["window_s"] = window_s;
  auto num = [](double x) { return std::isfinite(x) ? nlohmann::json(x) : nlohmann::json(nullptr); };
  for (const auto& s : subsets) {
    nlohmann::json per = nlohmann::json::array();
    for (double x : s.ate_m) per.push_back(num(x));
    j["subsets"].push_back({{"name", s.name},
                            {"frontend", s.frontend},
                            {"cameras", s.cameras},
                            {"start_s", s.start_s},
                            {"ate_m", {{"median", num(s.ate.median)}, {"min", num(s.ate_min_m)}, {"max", num(s.ate_max_m)},
                                       {"per_window", per}}},
                            {"backend_ms", {{"median", num(s.backend_ms.median)}, {"p95", num(s.backend_ms.p95)}}},
                            {"resets", s.resets}});
    if (has_map) {
      auto perWindow = [&](const std::vector<double>& v) {
        nlohmann::json a = nlohmann::json::array();
        for (double x : v) a.push_back(num(x));
        return a;
      };
      j["subsets"].back()["cloud"] = {
          {"max_dist_m", RunSummary::kCloudMaxDistM},
          {"points", {{"median", num(s.cloud_points_median)}, {"per_window", perWindow(s.cloud_points)}}},
          {"registered", {{"median", num(s.cloud_registered_median)}, {"per_window", perWindow(s.cloud_registered)}}},
          {"rmse_m", {{"median", num(s.cloud_rmse_median_m)}, {"per_window", perWindow(s.cloud_rmse_m)}}},
          {"icp_rmse_m", {{"median", num(s.cloud_icp_rmse_median_m)}, {"per_window", perWindow(s.cloud_icp_rmse_m)}}}};
    }
  }
  if (!true_tracks_skipped.empty()) j["true_tracks_skipped"] = true_tracks_skipped;
  j["ratio_to_true_tracks"] = ratio_to_true_tracks ? num(*ratio_to_true_tracks) : nlohmann::json(nullptr);
  j["ratio_to_best_single"] = ratio_to_best_single ? num(*ratio_to_best_single) : nlohmann::json(nullptr);
  return j.dump(2);
}

}  // namespace mcvio
