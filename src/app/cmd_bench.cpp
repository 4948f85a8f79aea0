// `mcvio bench frontend`: the front-end alone over a dataset, per camera and frame: wall and
// thread-CPU time, feature counts, track lengths, spread, and (simulated data) track error
// against the true correspondence. Several backends in one call run over the same data side
// by side — interleaved frame by frame — so their ratios come from one run.
#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>
#include <sstream>
#include <thread>

#include <malloc.h>

#include "commands.hpp"
#include "mcvio/core/error.hpp"
#include "mcvio/frontend/anchor_refine.hpp"
#include "mcvio/frontend/frontend.hpp"
#include "mcvio/frontend/track_quality.hpp"
#include "mcvio/frontend/vector_width.hpp"
#include "mcvio/io/calibration_import.hpp"
#include "mcvio/io/euroc_reader.hpp"
#include "mcvio/io/image_io.hpp"
#include "mcvio/io/trajectory_io.hpp"
#include "mcvio/pipeline/backend_bench.hpp"
#include "mcvio/pipeline/pipeline.hpp"
#include "progress.hpp"

namespace mcvio::app {

namespace {

struct BenchArgs {
  std::string dataset, config, groundtruth, frontend = "cpu,opencv", gyro_bias = "auto";
  std::vector<std::string> set;
  std::vector<int> cameras;
  int max_features = 0, frames = 0, warmup = 5;
  bool json = false;
};

std::string cpuModel() {
  std::ifstream in("/proc/cpuinfo");
  std::string line;
  while (std::getline(in, line))
    if (line.rfind("model name", 0) == 0) return line.substr(line.find(':') + 2);
  return "unknown";
}

nlohmann::json summaryJson(const Summary& s, bool mean, bool median, bool p95) {
  nlohmann::json j;
  if (mean) j["mean"] = s.mean;
  if (median) j["median"] = s.median;
  if (p95) j["p95"] = s.p95;
  return j;
}

// One backend's state over the run.
struct BackendRun {
  BackendRun(const Config& cfg, const EurocDataset& ds, const std::string& entry, const std::filesystem::path& dataset)
      : label(entry), fe(cfg, ds.cameras(), entry, 1, dataset), quality(ds.cameras().size()), last(ds.cameras().size()) {}
  std::string label;  // the --frontend entry as given ("cpu", "cpu:fast")
  Frontend fe;  // one thread: the CPU figures are per camera, as the targets are stated
  std::vector<TrackQuality> quality;
  std::vector<std::optional<CameraFeatures>> last;
  std::vector<double> wall, cpu, host;  // host: time outside the image engine's calls (engine backends)
  std::size_t camera_frames = 0, with_rotation = 0;
};

// The figures of one backend over the run.
nlohmann::json summarizeRun(const EurocDataset& ds, BackendRun& r, std::size_t frames) {
  for (auto& q : r.quality) q.finish();
  nlohmann::json j;
  j["frontend"] = r.fe.backend();
  j["label"] = r.label;
  if (const auto profile = r.fe.profile(); !profile.empty()) j["profile"] = profile;
  j["cameras"] = ds.cameras();
  j["frames"] = frames;
  j["wall_ms"] = summaryJson(summarize(r.wall), false, true, true);
  j["cpu_ms"] = summaryJson(summarize(r.cpu), false, true, true);
  if (!r.host.empty()) j["host_decisions_ms"] = summaryJson(summarize(r.host), false, true, true);
  // Share of camera frames tracked with the gyro's rotation (all but each camera's first,
  // unless the IMU fails to reach the images).
  j["gyro_rotation_share"] = r.camera_frames ? static_cast<double>(r.with_rotation) / static_cast<double>(r.camera_frames) : 0.0;
  // Overall figures over all cameras, and per camera.
  std::vector<double> feat, newf, occ, occ_tracked;
  nlohmann::json per = nlohmann::json::array();
  double err_median = 0, err_p95 = 0, outliers = 0, drift_median = 0, drift_p95 = 0, lag_mean = 0, lag_behind = 0, lag_ahead = 0;
  std::size_t err_count = 0, drift_count = 0, lag_count = 0;
  for (std::size_t s = 0; s < r.quality.size(); ++s) {
    const auto& q = r.quality[s];
    nlohmann::json pc;
    pc["camera"] = ds.cameras()[s];
    pc["features"] = {{"mean", q.features().mean}};
    pc["new_features"] = {{"mean", q.newFeatures().mean}};
    pc["track_length"] = summaryJson(q.trackLength(), true, true, false);
    pc["grid_occupancy"] = q.gridOccupancy();
    pc["grid_occupancy_tracked"] = q.gridOccupancyTracked();
    {
      // Where the features are: per cell of the 8x8 grid, the share of frames it held one.
      const auto cells = q.cellOccupancy();
      nlohmann::json rows = nlohmann::json::array();
      for (int y = 0; y < TrackQuality::kGrid; ++y)
        rows.push_back(std::vector<double>(cells.begin() + y * TrackQuality::kGrid, cells.begin() + (y + 1) * TrackQuality::kGrid));
      pc["grid_cells"] = rows;
    }
    if (q.hasTrackErrors()) {
      pc["track_error_px"] = summaryJson(q.trackError(), false, true, true);
      pc["outlier_rate"] = q.outlierRate();
      pc["track_drift_px"] = summaryJson(q.trackDrift(), false, true, true);
      const auto lag = q.trackLag();
      if (lag.count > 0) {
        pc["track_lag"] = {{"mean_fraction", lag.mean_fraction}, {"behind_share", lag.behind_share}, {"ahead_share", lag.ahead_share}};
        lag_mean += lag.mean_fraction * static_cast<double>(lag.count);
        lag_behind += lag.behind_share * static_cast<double>(lag.count);
        lag_ahead += lag.ahead_share * static_cast<double>(lag.count);
        lag_count += lag.count;
      }
      const auto td = q.trackDrift();
      drift_median += td.median * td.count;
      drift_p95 += td.p95 * td.count;
      drift_count += td.count;
      const auto te = q.trackError();
      err_median += te.median * te.count;
      err_p95 += te.p95 * te.count;
      outliers += q.outlierRate() * te.count;
      err_count += te.count;
    }
    feat.push_back(q.features().mean);
    newf.push_back(q.newFeatures().mean);
    occ.push_back(q.gridOccupancy());
    occ_tracked.push_back(q.gridOccupancyTracked());
    per.push_back(pc);
  }
  auto mean = [](const std::vector<double>& v) {
    double s = 0;
    for (double x : v) s += x;
    return v.empty() ? 0.0 : s / static_cast<double>(v.size());
  };
  j["features"] = {{"mean", mean(feat)}};
  j["new_features"] = {{"mean", mean(newf)}};
  {
    std::vector<double> tl_mean, tl_median;
    for (const auto& q : r.quality) tl_mean.push_back(q.trackLength().mean), tl_median.push_back(q.trackLength().median);
    j["track_length"] = {{"mean", mean(tl_mean)}, {"median", mean(tl_median)}};
  }
  j["grid_occupancy"] = mean(occ);
  j["grid_occupancy_tracked"] = mean(occ_tracked);
  if (err_count > 0) {
    // Count-weighted over cameras.
    j["track_error_px"] = {{"median", err_median / err_count}, {"p95", err_p95 / err_count}};
    j["outlier_rate"] = outliers / err_count;
  }
  if (drift_count > 0) j["track_drift_px"] = {{"median", drift_median / drift_count}, {"p95", drift_p95 / drift_count}};
  if (lag_count > 0) {
    const double n = static_cast<double>(lag_count);
    j["track_lag"] = {{"mean_fraction", lag_mean / n}, {"behind_share", lag_behind / n}, {"ahead_share", lag_ahead / n}};
  }
  j["per_camera"] = per;
  return j;
}

// All backends over the same data, interleaved frame by frame (the order alternating), so
// that each sees the machine in the same state: on these VMs the same code run twice in a row
// differed by 20 % in CPU time, which a run of one backend after the other takes for a
// difference between them.
std::vector<nlohmann::json> runBackends(const BenchArgs& a, const Config& cfg, const EurocDataset& ds,
                                        const std::vector<std::string>& backends) {
  std::vector<std::unique_ptr<BackendRun>> runs;
  for (const auto& b : backends) runs.push_back(std::make_unique<BackendRun>(cfg, ds, b, a.dataset));
  const auto events = ds.events(EurocDataset::EventOrder::ImuCoversFrames);  // gyro up to each image, as in mcvio run
  std::vector<RangeImage> last_range(ds.cameras().size());
  std::vector<CameraModelPtr> models;
  for (int c : ds.cameras()) models.push_back(cfg.cameras[static_cast<std::size_t>(c)].makeModel());
  const bool truth = ds.hasGroundTruth();
  std::size_t frames = 0, total = a.frames > 0 ? std::min<std::size_t>(a.frames, ds.frames().size()) : ds.frames().size();
  Progress progress(fmt::format("bench frontend {}", fmt::join(backends, ",")), total, !a.json);
  std::vector<RangeImage> range(ds.cameras().size());
  std::vector<FrontendFrame> out(runs.size());
  for (const auto& e : events) {
    if (const auto* imu = std::get_if<ImuSample>(&e)) {
      for (auto& r : runs) r->fe.addImu(*imu);
      continue;
    }
    if (frames >= total) break;
    const auto& frame = std::get<MultiCameraFrame>(e);
    // As `mcvio run` once initialised: rotations corrected by the estimator's bias, here the
    // ground truth's, and trusted (RANSAC on bearings then fits only the translation).
    if (a.gyro_bias == "groundtruth")
      if (const auto gt = groundTruthAt(ds.groundTruth(), frame.t))
        for (auto& r : runs) r->fe.setGyroBias(gt->bias_gyro);
    for (std::size_t k = 0; k < runs.size(); ++k) {
      const std::size_t i = frames % 2 == 0 ? k : runs.size() - 1 - k;
      out[i] = runs[i]->fe.process(frame);
    }
    // The simulator's range images, read once for all backends.
    for (std::size_t slot = 0; slot < ds.cameras().size(); ++slot) {
      range[slot] = RangeImage();
      if (!truth) continue;
      const CameraConfig& cc = cfg.cameras[static_cast<std::size_t>(ds.cameras()[slot])];
      const auto it = std::find_if(out[0].cameras.begin(), out[0].cameras.end(), [&](const CameraFeatures& cf) { return cf.camera == ds.cameras()[slot]; });
      if (it == out[0].cameras.end()) continue;
      const std::filesystem::path depth = ds.root() / cc.folder / "depth" / (std::to_string(it->t) + ".png");
      if (std::filesystem::exists(depth)) range[slot].mm = readPng16(depth, range[slot].width, range[slot].height);
    }
    for (std::size_t i = 0; i < runs.size(); ++i) {
      BackendRun& r = *runs[i];
      for (const auto& cf : out[i].cameras) {
        const std::size_t slot = static_cast<std::size_t>(
            std::find(ds.cameras().begin(), ds.cameras().end(), cf.camera) - ds.cameras().begin());
        const CameraConfig& cc = cfg.cameras[static_cast<std::size_t>(cf.camera)];
        if (frames >= static_cast<std::size_t>(a.warmup)) {
          r.wall.push_back(cf.wall_ms);
          r.cpu.push_back(cf.cpu_ms);
          if (cf.engine_wall_ms >= 0) r.host.push_back(cf.wall_ms - cf.engine_wall_ms);
        }
        ++r.camera_frames;
        r.with_rotation += cf.gyro_rotation;
        r.quality[slot].addFrame(cf, cc.width, cc.height);
        if (!range[slot].mm.empty() && r.last[slot] && !last_range[slot].mm.empty()) {
          // Stamps are already in the IMU clock (the reader applies the offsets).
          const auto Tp = poseAt(ds.groundTruth(), r.last[slot]->t), Tc = poseAt(ds.groundTruth(), cf.t);
          if (Tp && Tc)
            r.quality[slot].addTrackErrors(*r.last[slot], cf, last_range[slot], *Tp * cc.T_body_cam, *Tc * cc.T_body_cam,
                                           *models[slot]);
        }
        r.last[slot] = cf;
      }
    }
    for (std::size_t slot = 0; slot < range.size(); ++slot) last_range[slot] = std::move(range[slot]);
    for (const auto& im : frame.images)
      if (im) im->image.release();
    progress.update(++frames);
  }
  progress.finish();
  std::vector<nlohmann::json> result;
  for (auto& r : runs) result.push_back(summarizeRun(ds, *r, frames));
  return result;
}

int runBenchFrontend(const BenchArgs& a) {
  Config cfg = configForDataset(a.dataset, std::filesystem::path(a.config), a.set);
  if (a.max_features > 0) cfg.frontend.max_features = a.max_features;
  EurocReaderOptions ro;
  ro.cameras = a.cameras;
  ro.groundtruth = a.groundtruth;
  const EurocDataset ds = EurocDataset::open(a.dataset, cfg, ro);
  BenchArgs args = a;
  if (args.gyro_bias == "auto") args.gyro_bias = ds.hasGroundTruth() ? "groundtruth" : "none";
  if (args.gyro_bias == "groundtruth" && !ds.hasGroundTruth())
    throw Error("--gyro-bias", "groundtruth needs the dataset's state_groundtruth_estimate0/data.csv, which " +
                                   a.dataset + " lacks (or --groundtruth FILE)");
  std::vector<std::string> backends;
  std::stringstream ss(a.frontend);
  for (std::string b; std::getline(ss, b, ',');) backends.push_back(b);
  nlohmann::json runs = nlohmann::json::array();
  // Freed memory stays in the process: OpenCV allocates its float images anew every frame,
  // and on a VM the page faults of memory handed back and taken again cost the baseline
  // 4x its CPU time (32 vs 7.5 ms per frame measured). Our own backends reuse buffers and
  // are unaffected; the baseline is measured at its best.
  mallopt(M_MMAP_THRESHOLD, 64 << 20);
  mallopt(M_TRIM_THRESHOLD, 256 << 20);
  const nlohmann::json machine = {{"cpu", cpuModel()},
                                  {"cores", std::thread::hardware_concurrency()},
                                  {"threads_per_camera", 1},
                                  {"warmup_frames_excluded", a.warmup},
                                  {"malloc", "glibc, mmap threshold 64 MiB, trim threshold 256 MiB (freed memory kept)"},
                                  {"clock", "CLOCK_THREAD_CPUTIME_ID for cpu_ms, CLOCK_MONOTONIC for wall_ms"},
                                  {"gyro_bias", args.gyro_bias},
                                  {"lk_vector_lanes", fe::widestVectorLanes()},
                                  {"lk_vector_lanes_why", fe::vectorLanesReason()},
                                  {"anchor_sampler", fe::anchorSamplerName()}};
  for (auto& j : runBackends(args, cfg, ds, backends)) {
    j["machine"] = machine;
    runs.push_back(j);
  }
  if (a.json) {
    fmt::print("{}\n", runs.size() == 1 ? runs[0].dump(2) : runs.dump(2));
    return 0;
  }
  fmt::print("front-end benchmark: {} ({} frames, cameras {}), {} / {} cores, one thread per camera, freed memory kept (mallopt), "
             "gyro bias {}, LK vectors of {} floats ({}), anchored samples by {}\n", a.dataset, runs[0]["frames"].get<std::size_t>(), fmt::join(ds.cameras(), ","),
             cpuModel(), std::thread::hardware_concurrency(),
             args.gyro_bias == "groundtruth" ? "from the ground truth" : "none (rotations not trusted)", fe::widestVectorLanes(),
             fe::vectorLanesReason(), fe::anchorSamplerName());
  fmt::print("{:<8} {:>12} {:>12} {:>12} {:>12} {:>9} {:>7} {:>10} {:>10} {:>13} {:>8} {:>15}\n", "backend", "cpu ms med", "cpu ms p95",
             "wall ms med", "wall ms p95", "features", "new", "track len", "occupancy", "err px med/95", "outliers", "drift px med/95");
  for (const auto& r : runs) {
    const bool err = r.contains("track_error_px");
    const bool drift = r.contains("track_drift_px");
    fmt::print("{:<8} {:>12.3f} {:>12.3f} {:>12.3f} {:>12.3f} {:>9.1f} {:>7.1f} {:>10.1f} {:>10.3f} {:>13} {:>8} {:>15}\n",
               r["label"].get<std::string>(), r["cpu_ms"]["median"].get<double>(), r["cpu_ms"]["p95"].get<double>(),
               r["wall_ms"]["median"].get<double>(), r["wall_ms"]["p95"].get<double>(), r["features"]["mean"].get<double>(),
               r["new_features"]["mean"].get<double>(), r["track_length"]["mean"].get<double>(), r["grid_occupancy"].get<double>(),
               err ? fmt::format("{:.3f}/{:.3f}", r["track_error_px"]["median"].get<double>(), r["track_error_px"]["p95"].get<double>())
                   : std::string("-"),
               err ? fmt::format("{:.4f}", r["outlier_rate"].get<double>()) : std::string("-"),
               drift ? fmt::format("{:.3f}/{:.3f}", r["track_drift_px"]["median"].get<double>(), r["track_drift_px"]["p95"].get<double>())
                     : std::string("-"));
  }
  for (const auto& r : runs)
    if (r.contains("track_lag"))
      fmt::print("{}: drift along the true motion {:+.2e} of the displacement (mean); {:.2f} % of samples > 10 % behind, {:.2f} % ahead\n",
                 r["label"].get<std::string>(), r["track_lag"]["mean_fraction"].get<double>(),
                 100 * r["track_lag"]["behind_share"].get<double>(), 100 * r["track_lag"]["ahead_share"].get<double>());
  fmt::print("grid occupancy by tracked features (seen in an earlier frame too):");
  for (const auto& r : runs) fmt::print(" {} {:.3f}", r["label"].get<std::string>(), r["grid_occupancy_tracked"].get<double>());
  fmt::print("\n");
  fmt::print("camera frames tracked with the gyro's rotation: {:.1f} %\n", 100 * runs[0]["gyro_rotation_share"].get<double>());
  for (const auto& r : runs)
    if (r.contains("host_decisions_ms"))
      fmt::print("{}: time outside the image engine (the tracker's decisions, on the host with any engine): median {:.3f} ms, p95 {:.3f} ms\n",
                 r["label"].get<std::string>(), r["host_decisions_ms"]["median"].get<double>(), r["host_decisions_ms"]["p95"].get<double>());
  // Each run against the baseline (the first opencv run; without one, the first run).
  std::size_t ref = 0;
  for (std::size_t i = 0; i < runs.size(); ++i)
    if (runs[i]["frontend"] == "opencv") {
      ref = i;
      break;
    }
  for (std::size_t i = 0; i < runs.size(); ++i)
    if (i != ref)
      fmt::print("cpu time ratio {}/{}: {:.3f}\n", runs[i]["label"].get<std::string>(), runs[ref]["label"].get<std::string>(),
                 runs[i]["cpu_ms"]["median"].get<double>() / std::max(1e-9, runs[ref]["cpu_ms"]["median"].get<double>()));
  return 0;
}

struct BackendArgs {
  std::string dataset, config, groundtruth, frontend = "cpu";
  std::vector<std::string> set;
  int windows = 5;
  double window_s = 30.0;
  bool no_true_tracks = false, json = false, quiet = false;
};

int runBenchBackendCmd(const BackendArgs& a) {
  BackendBenchOptions o;
  o.dataset = a.dataset;
  o.config = a.config;
  o.groundtruth = a.groundtruth;
  o.config_set = a.set;
  o.frontend = a.frontend;
  o.windows = a.windows;
  o.window_s = a.window_s;
  o.true_tracks = !a.no_true_tracks;
  std::unique_ptr<Progress> bar;
  if (!a.quiet) o.progress = progressCallback(bar, "bench backend");
  const BackendBenchResult r = runBackendBench(o);
  if (bar) bar->finish();
  if (a.json) {
    fmt::print("{}\n", r.json());
    return 0;
  }
  fmt::print("back-end on {}: {} windows of {:.0f} s, ground-truth start, offline\n", r.dataset, r.windows, r.window_s);
  fmt::print("{:<22} {:>12} {:>12} {:>12} {:>16} {:>7}{}\n", "subset", "ATE cm med", "min", "max", "backend ms med/95", "resets",
             r.has_map ? fmt::format(" {:>16} {:>13} {:>9}", "cloud reg/points", "cloud RMSE cm", "after ICP") : "");
  for (const auto& s : r.subsets)
    fmt::print("{:<22} {:>12.2f} {:>12.2f} {:>12.2f} {:>16} {:>7}{}\n", s.name, 100 * s.ate.median, 100 * s.ate_min_m, 100 * s.ate_max_m,
               fmt::format("{:.2f}/{:.2f}", s.backend_ms.median, s.backend_ms.p95), s.resets,
               r.has_map ? fmt::format(" {:>16} {:>13.2f} {:>9.2f}",
                                       fmt::format("{:.0f}/{:.0f}", s.cloud_registered_median, s.cloud_points_median),
                                       100 * s.cloud_rmse_median_m, 100 * s.cloud_icp_rmse_median_m)
                         : "");
  if (r.has_map)
    fmt::print("cloud: landmarks within {:.2f} m of the map's surface (map.ply), median over the windows; RMSE of those as "
               "estimated and after point-to-plane ICP\n",
               RunSummary::kCloudMaxDistM);
  if (!r.true_tracks_skipped.empty()) fmt::print("true tracks: skipped, {}\n", r.true_tracks_skipped);
  if (r.ratio_to_best_single) fmt::print("ATE all cameras / best single camera, median over windows: {:.2f}\n", *r.ratio_to_best_single);
  if (r.ratio_to_true_tracks) fmt::print("ATE cpu tracks / true tracks, median over windows: {:.2f}\n", *r.ratio_to_true_tracks);
  return 0;
}

}  // namespace

void addBenchCommand(CLI::App& app, Commands& commands) {
  auto args = std::make_shared<BenchArgs>();
  CLI::App* bench = app.add_subcommand("bench", "Benchmarks of mcvio's stages on a dataset");
  bench->require_subcommand(1);
  CLI::App* fe = bench->add_subcommand("frontend", "The front-end alone: time per frame per camera, tracking quality");
  fe->add_option("--dataset", args->dataset, "dataset folder, or a ROS bag (with --config)")->required();
  fe->add_option("--config", args->config, "config (default: DATASET/mcvio.yaml or its sensor.yaml files)");
  addGroundTruthOption(fe, args->groundtruth, ", for --gyro-bias");
  addSetOption(fe, args->set);
  fe->add_option("--frontend", args->frontend, "backend(s), comma-separated: cpu, opencv, cuda, groundtruth (simulated data); cpu:fast / cuda:fast for the fast profile")
      ->capture_default_str();
  fe->add_option("--cameras", args->cameras, "camera indices, e.g. 0,1 (default: all)")->delimiter(',');
  fe->add_option("--max-features", args->max_features, "feature budget per camera (default: the config's)")->check(positive());
  fe->add_option("--frames", args->frames, "stop after this many frames (default: all)")->check(positive());
  fe->add_option("--warmup", args->warmup, "frames left out of the timing statistics")->capture_default_str()->check(nonNegative());
  fe->add_option("--gyro-bias", args->gyro_bias,
                 "gyro rotations corrected by the ground truth's bias and trusted, as in a running system (groundtruth), or "
                 "raw (none); auto: groundtruth where the dataset has it")
      ->check(CLI::IsMember({"auto", "groundtruth", "none"}))
      ->capture_default_str();
  fe->add_flag("--json", args->json, "print JSON on stdout (one object per backend; an array for several)");
  commands.push_back({fe, [args] { return runBenchFrontend(*args); }});

  auto bargs = std::make_shared<BackendArgs>();
  CLI::App* be = bench->add_subcommand("backend", "The back-end experiment: ATE over windows for all cameras, each alone, and true tracks");
  be->add_option("--dataset", bargs->dataset,
                 "dataset folder with ground truth, or a ROS bag with --config and --groundtruth")
      ->required();
  be->add_option("--config", bargs->config, "config (default: DATASET/mcvio.yaml or its sensor.yaml files)");
  addGroundTruthOption(be, bargs->groundtruth);
  addSetOption(be, bargs->set);
  be->add_option("--frontend", bargs->frontend, "front-end for the camera subsets: cpu, opencv, cuda; cpu:fast / cuda:fast for the fast profile")->capture_default_str();
  be->add_option("--windows", bargs->windows, "evenly spaced windows, each from a ground-truth start")->capture_default_str()->check(positive());
  be->add_option("--window", bargs->window_s, "seconds per window")->capture_default_str()->check(positive());
  be->add_flag("--no-true-tracks", bargs->no_true_tracks, "leave out the true-track subset");
  be->add_flag("--json", bargs->json, "print JSON on stdout");
  be->add_flag("--quiet", bargs->quiet, "no progress display");
  commands.push_back({be, [bargs] { return runBenchBackendCmd(*bargs); }});
}

}  // namespace mcvio::app
